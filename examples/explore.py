from abm.explore import run_explore
from abm.sensitivity import parse_factor, run_sensitivity

if __name__ == "__main__":  # worker processes import this script
    res = run_explore("zero-sum", "results/explore-zs", quick=True, replications=2, seed=1)
    print(res.table[["rank", "eta", "update_order", "mappings", "score"]])
    factors = [parse_factor("eta=0.001:0.05"), parse_factor("shot_factor=0.02:0.2")]
    sa = run_sensitivity(
        "tracking", "morris", factors, "results/sa-tracking-py", samples=4, replications=2,
        seed=1, fixed={"n_robots": 20, "shot_model": "eq47", "collect_every": 10},
    )  # fmt: skip
    best = sa.indices[sa.indices.metric == "best_location_error"]
    print(best[["parameter", "mu_star", "mu_star_conf", "above_noise"]])
    print(sa.describe("best_location_error"))  # the sentence, from the intervals
