# The README's notebook example: prepare a packing, shear it, plot sigma(gamma) and colour the
# particles by their stress sigma_i. Run from the repository root (CI runs it as written).
import matplotlib.pyplot as plt, softshear

cfg = softshear.Config.from_file("examples/quick.toml", system__n=500)
sim = softshear.Simulation(cfg)                # random packing at phi = 0.64
sim.relax()                                    # FIRE at fixed volume
curve = [sim.shear(50) or sim.observables() for _ in range(100)]   # strain 0.5, 100 looks
fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
a.plot([o["strain"] for o in curve], [o["sigma_el"] for o in curve]); a.set(xlabel="strain", ylabel="sigma_el")
x, o = sim.state()["positions"], curve[-1]
b.scatter(x[:, 0], x[:, 1], c=o["sigma_i"], s=12, cmap="viridis"); b.set(xlabel="x", ylabel="y")
fig.savefig("shear.png", dpi=100)
