from abm.sweep import Sweep, read_results, rerun, run_sweep

if __name__ == "__main__":  # needed: worker processes import this script
    sweep = Sweep(
        "zero-sum", {"eta": [0.1, 0.5, 1.0], "n_iterations": 1000}, replications=10, seed=1
    )
    run_sweep(sweep, "results/zs", engine="processes")  # or "serial", "dask"
    # one row per run: run_id, replication, seed, params, status, error, wall_time, metrics
    df = read_results("results/zs")
    row, model = rerun("results/zs", 17)  # run 17 alone; same as Model(**params, rng=seed)

    # an explicit list of design points (same run ids, identity, resume and reading)
    points = [{"eta": 0.1, "update_order": "paper"}, {"eta": 1.0, "update_order": "beliefs-first"}]
    designed = Sweep("zero-sum", {"n_iterations": 500}, points=points, replications=5, seed=2)
    run_sweep(designed, "results/zs-points", engine="processes")
    print(read_results("results/zs-points").groupby("eta")["exploitability"].mean())
