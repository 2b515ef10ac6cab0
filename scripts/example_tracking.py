"""docs/scenarios/tracking.md's example (run: `.venv/bin/python scripts/example_tracking.py`)."""

from models.tracking import Reading, TargetTrackingModel

model = TargetTrackingModel(n_robots=20, shot_model="eq47", max_seconds=1000, rng=1)
metrics = model.run()  # one mission: a compiled step per second until all are home
print(metrics["best_location_error"], metrics["total_time"])
frame = model.datacollector.get_model_vars_dataframe()  # one row per step
print(frame.loc[[20, 60, 100], ["n_active", "mean_courage", "largest_cluster_fraction"]])
print(model.swarm.traits[:3])  # the swarm's arrays: positions, traits, states, rewards

# neighbour shielding: P(shot) / (1 + s * other active robots within 2 sigma_R)
shielded = TargetTrackingModel(
    n_robots=20, shot_model="eq47", reading=Reading(shielding=1.0), rng=1
)
print(shielded.run()["total_time"])
