"""Does a buckling costal break help a wing clear an obstacle? (the paper's open question, §5)

The wing's base turns at the wingbeat's rate into a post at 90 % of the span; the large-deflection
wing bends around it until it slips past. For each critical hinge angle θc we ask: at what base
angle does the wing clear the post, and how high does the vein's stress get? The homogeneous wing
(no costal break) and the costal break that never buckles (cb) are the references.

Run from the repository's root after `pip install ".[examples]"`:

    python examples/python/clearance.py           # the full θc list, about 2 s
    python examples/python/clearance.py --quick   # three θc

It prints the table and writes clearance.png (here, or into $WINGSTRIKE_EXAMPLE_OUT).
"""

import os
import sys

import matplotlib.pyplot as plt

import wingstrike as ws

# %% run the study: one call, the same numbers as `wingstrike clearance --json`
theta_c = [2, 6, 12] if "--quick" in sys.argv else [2, 4, 6, 8, 10, 12, 15, 19.1]
study = ws.clearance(radius_frac=0.9, friction=0.3, theta_c_deg=theta_c)
cases = study.tables["cases"]  # a pandas DataFrame: one row per wing
print(cases[["case", "theta_c_deg", "cleared", "clear_base_angle_deg", "peak_stress", "buckled"]])

# %% the references and the buckling wings
homog = cases[cases["case"] == "homog"].iloc[0]
cb = cases[cases["case"] == "cb"].iloc[0]
buckle = cases[cases["case"] == "buckle"].sort_values("theta_c_deg")

fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
for ax, column, scale, label in [
    (a1, "clear_base_angle_deg", 1.0, "base angle to clear the post [deg]"),
    (a2, "peak_stress", 1e-6, "peak stress [MPa]"),
]:
    ax.plot(buckle["theta_c_deg"], buckle[column] * scale, "o-", label="buckling hinge")
    ax.axhline(homog[column] * scale, color="k", ls="--", label="homogeneous")
    ax.axhline(cb[column] * scale, color="grey", ls=":", label="costal break, never buckles")
    ax.set_xlabel("critical hinge angle θc [deg]")
    ax.set_ylabel(label)
a1.legend(frameon=False)
fig.suptitle(f"Clearing a post at r = {study['radius_frac']} L (large deflection)")

out = os.path.join(os.environ.get("WINGSTRIKE_EXAMPLE_OUT", "."), "clearance.png")
fig.savefig(out, dpi=120)
print(f"cleared by every wing: {bool(cases['cleared'].all())}; figure: {out}")
