# A small sweep from Python and its ensemble tables as DataFrames (pandas), then the stress
# series of one task. Run from the repository root; about a minute on 2 cores.
import softshear

s = softshear.sweep("examples/sweeps/tiny.toml", "out/py-sweep", jobs=2)
print(s.tasks[["name", "done"]])
print(s.ensemble[["phi", "rate", "samples", "sigma_el", "chi_sigma", "chi_sigma_se"]])
task = s.task(s.tasks["name"][0])
print(task.summary["steady_state"]["chi_sigma"], task.timeseries["sigma_el"].describe())
