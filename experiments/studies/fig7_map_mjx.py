"""Cross-check of a Fig. 7 map folder in MuJoCo MJX (pre-registration §5).

Every run's final centre is re-simulated in MJX (float32; Coulomb friction as MuJoCo's
``frictionloss``), one compiled rollout per (pole, friction) model with the input scaling
and episode length per rollout, and labelled as in the map (balancing: return >= T/4;
spinning: not balancing and >= 2 turns). Writes ``mjx_check.json`` (per cell: twin and MJX
counts, label agreement) and ``mjx_trajectories.png`` (the PyBrain variant's best centre
and one spinning centre in both simulators) into the folder.

    python -m experiments.studies.fig7_map_mjx results/fig7_map/gpu_map
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from experiments.lib import plots, records
from experiments.studies import fig7_map_report as report
from experiments.studies.fig7_design import (GROUPS, MJX_CHECK_FILE, PYBRAIN_VARIANT, read_meta,
                                             read_runs)


def mjx_rollouts(mjcf: str, params, angle_scale, velocity_scale, num_steps, max_steps: int):
    """MJX ``(returns, final qpos)`` of controllers ``params`` ``(P, 3)`` on one model, the
    scales and episode lengths per rollout (as
    :func:`jpgpe.tasks.pendulum.traced_constants.returns`)."""
    import jax
    import jax.numpy as jnp

    from jpgpe.tasks.pendulum import physics, simulators

    sim = simulators.mjx(mjcf, jnp.float32)

    def one(w, a_s, v_s, steps):
        def body(carry, t):
            data, ret, last = carry
            x = w[0] + w[1] * physics.wrap_angle(data.qpos[0]) * a_s + w[2] * data.qvel[0] * v_s
            data = sim.advance(data, jnp.tanh(x)[None])
            q = data.qpos[0]
            ret = ret + ((physics.distance_from_upright(q) < physics.REWARD_ZONE)
                         & (t < steps)).astype(jnp.float32)
            return (data, ret, jnp.where(t == steps - 1, q, last)), q

        zero = jnp.zeros((), jnp.float32)
        (_, ret, last), qs = jax.lax.scan(body, (sim.init(), zero, zero),
                                          jnp.arange(max_steps, dtype=jnp.int32))
        return ret, last, qs

    f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
    return jax.jit(jax.vmap(one))(f32(params), f32(angle_scale), f32(velocity_scale),
                                  jnp.asarray(num_steps, jnp.int32))


def model_of(v) -> str:
    """The MJCF of a map variant (dict of ``fig7_design.design``)."""
    from jpgpe.tasks.pendulum import physics
    from jpgpe.tasks.pendulum.mjcf import make_mjcf

    return make_mjcf(v["u_max"], v["damping"], 0.01, pole=physics.POLES[v["pole"]],
                     frictionloss=v["coulomb"])


def recheck(d, variants, params) -> dict:
    """MJX returns, final angles and angle trajectories of ``params`` (one row per run of
    ``d``), grouped by (pole, friction)."""
    from jpgpe.tasks.pendulum.traced_constants import SCALINGS

    by_index = {v["index"]: v for v in variants}
    n = len(d["variant_index"])
    ret, last = np.zeros(n), np.zeros(n)
    for key in sorted({(v["pole"], v["friction"]) for v in variants}):
        rows = np.flatnonzero([(by_index[i]["pole"], by_index[i]["friction"]) == key
                               for i in d["variant_index"]])
        vs = [by_index[i] for i in d["variant_index"][rows]]
        scales = np.array([SCALINGS[v["scaling"]] for v in vs])
        steps = np.array([v["num_steps"] for v in vs])
        r, q, _ = mjx_rollouts(model_of(vs[0]), params[rows], scales[:, 0], scales[:, 1],
                               steps, int(steps.max()))
        ret[rows], last[rows] = np.asarray(r), np.asarray(q)
        print(f"[mjx] {key}: {len(rows)} centres", flush=True)
    return {"return": ret, "final_qpos": last}


def compare(d, variants, mjx) -> list[dict]:
    """Per cell: balancing / spinning counts in the twin and in MJX, label agreement."""
    out = []
    for v in variants:
        for g in GROUPS:
            m = (d["group"] == g) & (d["variant_index"] == v["index"])
            if not m.any():
                continue
            twin = report.labels(d["centre_return"][m], d["centre_final_qpos"][m], v["num_steps"])
            mj = report.labels(mjx["return"][m], mjx["final_qpos"][m], v["num_steps"])
            out.append({"variant": v["name"], "algorithm": g, "runs": int(m.sum()),
                        "twin_balancing": int((twin == "balancing").sum()),
                        "mjx_balancing": int((mj == "balancing").sum()),
                        "twin_spinning": int((twin == "spinning").sum()),
                        "mjx_spinning": int((mj == "spinning").sum()),
                        "label_agreement": float((twin == mj).mean())})
    return out


def merged_check(folders, rows) -> dict | None:
    """The ``mjx_check.json`` cells of ``folders`` summed per (variant, algorithm), for the
    merged map whose cells are ``rows``; the pre-registered verdicts recomputed with the MJX
    labels, and the cells whose verdict differs. None when a folder has no check. Raises
    ``ValueError`` when the summed twin counts are not ``rows``' (checks of other runs)."""
    paths = [Path(f) / MJX_CHECK_FILE for f in folders]
    if not all(p.is_file() for p in paths):
        return None
    keys = ("runs", "twin_balancing", "mjx_balancing", "twin_spinning", "mjx_spinning")
    sums = {}
    for p in paths:
        for c in json.loads(p.read_text())["cells"]:
            s = sums.setdefault((c["variant"], c["algorithm"]), dict.fromkeys(keys + ("agree",), 0))
            for k in keys:
                s[k] += c[k]
            s["agree"] += round(c["label_agreement"] * c["runs"])
    for r in rows:
        s = sums.get((r["variant"], r["algorithm"]))
        if s is None or (s["runs"], s["twin_balancing"], s["twin_spinning"]) != (
                r["runs"], r["centre_balancing"], r["centre_spinning"]):
            raise ValueError(f"the MJX checks of {', '.join(map(str, folders))} do not cover "
                             f"the runs of {r['variant']} / {r['algorithm']}: rerun "
                             "fig7_map_mjx on every merged folder")
    cells = [{"variant": v, "algorithm": g, **s, "label_agreement": s["agree"] / s["runs"]}
             for (v, g), s in sums.items()]
    mjx_rows = [dict(r, centre_balancing=s["mjx_balancing"], centre_spinning=s["mjx_spinning"])
                for r in rows for s in [sums[(r["variant"], r["algorithm"])]]]
    twin_ver = {(x["variant"], x["algorithm"]): x for x in report.verdicts(rows)}
    flags = ("contrast", "direction", "reversed")
    changed = [x for x in report.verdicts(mjx_rows)
               if any(x[f] != twin_ver[(x["variant"], x["algorithm"])][f] for f in flags)]
    runs = sum(c["runs"] for c in cells)
    return {"cells": cells, "runs": runs,
            "label_agreement_overall": sum(c["agree"] for c in cells) / runs,
            "verdicts_changed_under_mjx": changed, "merged_from": [str(f) for f in folders]}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("folder", type=Path, help="a folder written by experiments.studies.fig7_map")
    args = p.parse_args(argv)
    d = read_runs(args.folder)
    variants = read_meta(args.folder)["variants"]
    meta = records.metadata(None, command=records.command_line(
        "experiments.studies.fig7_map_mjx", argv))
    mjx = recheck(d, variants, d["centre"])
    cells = compare(d, variants, mjx)
    flips = [c for c in cells if c["twin_balancing"] != c["mjx_balancing"]]
    records.write_json(args.folder / MJX_CHECK_FILE, {
        "cells": cells, "cells_with_other_balancing_count": len(flips),
        "label_agreement_overall": float(np.mean([c["label_agreement"] for c in cells])),
        "mjx_centre_return": mjx["return"].tolist(), "meta": meta})
    for c in cells:
        print(f"{c['variant']:38s} {c['algorithm']:14s} balancing twin {c['twin_balancing']:2d} "
              f"MJX {c['mjx_balancing']:2d}  spinning twin {c['twin_spinning']:2d} MJX "
              f"{c['mjx_spinning']:2d}  agreement {c['label_agreement']:.2f}")
    trajectory_figure(args.folder / "mjx_trajectories.png", d, variants)


def trajectory_figure(path: Path, d, variants) -> None:
    """The PyBrain variant's best final centre and one spinning centre: angle from upright
    over time in the twin and in MJX."""
    import jax.numpy as jnp

    from jpgpe.tasks.pendulum import physics
    from jpgpe.tasks.pendulum.traced_constants import SCALINGS

    v = next((v for v in variants if v["name"] == PYBRAIN_VARIANT), None)
    if v is None:
        return
    m = np.flatnonzero(d["variant_index"] == v["index"])
    lab = report.labels(d["centre_return"][m], d["centre_final_qpos"][m], v["num_steps"])
    picks = [m[np.argmax(d["centre_return"][m])]]
    picks += [m[i] for i in np.flatnonzero(lab == "spinning")[:1]]
    w = d["centre"][picks]
    scale = SCALINGS[v["scaling"]]
    _, _, q_mjx = mjx_rollouts(model_of(v), w, [scale[0]] * len(w), [scale[1]] * len(w),
                               [v["num_steps"]] * len(w), v["num_steps"])
    twin = [physics_trajectory(v, wi) for wi in w]
    plt = plots.pyplot()
    fig, axes = plt.subplots(len(w), 1, figsize=(9, 2.6 * len(w)), dpi=100, squeeze=False)
    t = 0.01 * np.arange(1, v["num_steps"] + 1)
    for ax, qt, qm, wi, i in zip(axes[:, 0], twin, np.asarray(q_mjx), w, picks):
        for q, name in ((qt, "twin"), (qm, "MJX")):
            ax.plot(t, np.asarray(physics.distance_from_upright(jnp.asarray(q))), lw=0.8,
                    label=name)
        ax.axhline(physics.REWARD_ZONE, color="k", ls=":", lw=0.8)
        ax.set_title(f"{d['group'][i]} run {d['run_index'][i]}: w = {np.round(wi, 2).tolist()}",
                     fontsize=8)
        ax.set_ylabel("|angle from upright|")
        ax.legend(fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    fig.tight_layout()
    plots.save(fig, path)
    plt.close(fig)


def physics_trajectory(v, w):
    """The twin's unwrapped angle over the episode of controller ``w`` on variant ``v``."""
    from jpgpe.tasks.pendulum import physics
    from jpgpe.tasks.pendulum.task import Pendulum
    from jpgpe.tasks.pendulum.traced_constants import SCALINGS

    a_s, v_s = SCALINGS[v["scaling"]]
    task = Pendulum(simulator="analytic", pole=v["pole"], damping=v["damping"],
                    coulomb=v["coulomb"], num_steps=v["num_steps"],
                    torque_ratio=v["u_max"] / physics.POLES[v["pole"]].gravity_torque,
                    angle_scale=a_s, velocity_scale=v_s)
    return np.asarray(task.trajectory(np.asarray(w, np.float32))["qpos"])


if __name__ == "__main__":
    main()
