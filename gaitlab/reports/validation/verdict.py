"""Plain-words conclusions of a validation: :func:`verdict` for a gait report, :func:`run_verdict` for
run folders. Reads the JSON-ready report dicts only. Engine-free."""

from __future__ import annotations

import math

from gaitlab.engine.metrics import SLIP_SPEED_THRESHOLD
from gaitlab.reports.validation.stats import num

#: slip_distance_ratio above which a gait's progress "relies on foot sliding" / shows "noticeable sliding"
SLIP_RELIES = 0.5
SLIP_NOTICEABLE = 0.25
#: relative change of distance across the timestep sweep above which a gait depends on the integrator
TIMESTEP_SENSITIVE = 0.15
#: every friction factor of the sweep other than 1 gives less than this share of the nominal distance: a peak
PEAK_SHARE = 0.85
#: a roll / pitch maximum reached before this time [s] is called a landing transient in the verdict
TRANSIENT_S = 0.5
#: a final heading further than this from +x [deg] on some engine: the gait turns, and its forward distance
#: depends on how far it turned
TURNING_DEG = 45.0


def _fmt(v, unit: str = "") -> str:
    """A number with 3 significant figures and its unit; n/a for None, yes / no for booleans."""
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    s = f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return f"{s} {unit}".strip()


#: How the engines are named in sentences (a default for the built-ins; any other engine by its name).
ENGINE_LABELS = {"mujoco": "MuJoCo", "pybullet": "PyBullet", "drake": "Drake"}
#: Metrics given in per cent in sentences (ratios in [0, 1]).
PERCENT = ("slip_distance_ratio", "slip_share_mean", "duty_factor_mean")
#: How an outlier engine's sentence starts, per metric: (when its value is the larger, the smaller).
OUTLIER_PHRASES = {
    "distance_m": ("walks further", "walks less far"),
    "speed_mps": ("walks faster", "walks slower"),
    "slip_distance_ratio": ("slides", "grips"),
    "slip_share_mean": ("slips through more of the stance", "slips through less of the stance"),
    "slip_speed_mean_mps": ("slides faster in stance", "slides slower in stance"),
    "cot": ("costs more energy per metre", "costs less energy per metre"),
    "energy_j": ("spends more energy", "spends less energy"),
    "duty_factor_mean": ("keeps its feet down longer", "keeps its feet down less"),
    "height_mean_m": ("carries the body higher", "carries the body lower"),
    "flipped": ("flips", "stays upright"),
    "fell": ("falls", "stays up"),
}
#: The unit word after a per-cent value in an outlier sentence.
PERCENT_WORDS = {"slip_distance_ratio": " slip", "slip_share_mean": " of stance slipping",
                 "duty_factor_mean": " duty factor"}


def engine_label(engine: str) -> str:
    """How ``engine`` is named in a sentence (:data:`ENGINE_LABELS`, else its name)."""
    return ENGINE_LABELS.get(engine, engine)


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _value(row: dict, engine: str) -> str:
    v = row["values"][engine]
    if isinstance(v, bool) or v is None:
        return _fmt(v)
    v = num(v)
    if v is not None and row["metric"] in PERCENT:
        return f"{v * 100:.0f} %"
    return _fmt(v, row["unit"])


def outlier_sentence(row: dict, engines: list[str]) -> str:
    """"PyBullet slides: 55 % slip where MuJoCo and Drake give 12 % and 15 %." for a row with an outlier."""
    e = row["outlier"]
    others = [o for o in engines if o != e and row["values"].get(o) is not None]
    labels = [engine_label(o) for o in others]
    mine = row["values"][e]
    if isinstance(mine, bool):
        up, down = OUTLIER_PHRASES.get(row["metric"], (f"is {row['label']}", f"is not {row['label']}"))
        if mine:
            return f"{engine_label(e)} {up} where {_and(labels)} do not."
        plural = {"flipped": "flip", "fell": "fall"}.get(row["metric"], f"are {row['label']}")
        return f"{engine_label(e)} {down} where {_and(labels)} {plural}."
    up, down = OUTLIER_PHRASES.get(row["metric"], (None, None))
    larger = num(mine) > max(num(row["values"][o]) for o in others)
    word = PERCENT_WORDS.get(row["metric"], "")
    if up is None:
        head = f"{engine_label(e)} is the outlier on {row['label']}: {_value(row, e)}"
    else:
        head = f"{engine_label(e)} {up if larger else down}: {_value(row, e)}{word}"
    return (f"{head} where {_and(labels)} give {_and([_value(row, o) for o in others])} "
            f"(tolerance {row['tolerance']}).")


def agreement_lines(report: dict, rows: list[dict]) -> list[str]:
    """The verdict's lines on the engines against one another: how many metrics every pair of engines
    agrees on, each disagreement (with three engines or more: the outlier, where two agree and one does
    not), whether the gait transfers, and which engine is the odd one out most often."""
    out: list[str] = []
    engines = report["backends"]
    metrics = report["metrics"]
    ref = engines[0]
    agree = [r for r in rows if r["flag"] == "pass"]
    differ = [r for r in rows if r["flag"] == "warn"]
    who = " and ".join(engines) if len(engines) == 2 else f"all {len(engines)} engines ({', '.join(engines)})"
    out.append(f"{len(agree)} of {len(agree) + len(differ)} compared metrics agree between {who} within their "
               "tolerances" + (f": {', '.join(r['label'] for r in agree)}." if agree else "."))
    for r in differ:
        note = ""
        diffs = [abs(d) for d in r["diff"].values() if d is not None]
        if r.get("spread") and diffs and max(diffs) <= 2 * r["spread"]:
            note = " — but within twice the run-to-run spread over seeds, so not a clear engine difference"
        if r["metric"] in ("roll_max_deg", "pitch_max_deg"):
            worst = max(engines, key=lambda e: num(metrics[e].get(r["metric"])) or 0.0)
            when = num(metrics[worst].get(r["metric"].replace("_deg", "_t_s")))
            if when is not None and when <= TRANSIENT_S:
                note += (f" — {worst}'s maximum comes at t = {when:.2f} s, in the landing transient after "
                         "the robot is placed")
        if r.get("outlier"):
            sentence = outlier_sentence(r, engines)
            out.append(sentence[:-1] + note + "." if note else sentence)
            continue
        vals = ", ".join(f"{e} {_value(r, e)}" for e in engines)
        pairs = ""
        if len(engines) > 2:
            ok = [k.replace("|", "–") for k, v in (r.get("pairs") or {}).items() if v]
            pairs = (f"; only {_and(ok)} agree" if len(ok) > 1 else f"; only {ok[0].replace('–', ' and ')} agree"
                     if ok else "; no two engines agree")
        out.append(f"They differ on {r['label']} ({vals}; tolerance {r['tolerance']}{pairs}){note}.")
    key = {r["metric"]: r for r in rows}

    def flag(k):
        return key[k]["flag"] if k in key else None

    if all(flag(k) == "pass" for k in ("distance_m", "lateral_m", "heading_error_deg", "flipped")):
        out.append(f"The gait transfers: it walks the same distance in the same direction on every engine "
                   f"(reference {ref}).")
    elif flag("distance_m") == "warn":
        d = ", ".join(f"{e} {_fmt(metrics[e]['distance_m'], 'm')}" for e in engines)
        odd = key["distance_m"].get("outlier")
        if odd:
            rest = [engine_label(e) for e in engines if e != odd]
            out.append(f"The gait walks the same distance on {_and(rest)} but not on {engine_label(odd)} ({d}): "
                       f"by the majority of engines, the distance is a property of the gait and "
                       f"{engine_label(odd)}'s is the engine's.")
        else:
            out.append(f"The gait does not transfer as is: the forward distance differs ({d}).")
        out += turning_lines(report)
    if len(engines) > 2:
        odd: dict[str, list[str]] = {}
        for r in differ:
            if r.get("outlier"):
                odd.setdefault(r["outlier"], []).append(r["label"])
        if odd:
            ranked = sorted(odd.items(), key=lambda kv: -len(kv[1]))
            out.append("Where two engines agree and one does not, the odd one out is "
                       + "; ".join(f"{engine_label(e)} on {len(ls)} metric{'s' if len(ls) > 1 else ''} "
                                   f"({', '.join(ls)})" for e, ls in ranked) + ".")
        elif differ:
            out.append("No engine is the odd one out on any metric: where the engines differ, none of them "
                       "stands alone against the others agreeing.")
    return out


def turning_lines(report: dict) -> list[str]:
    """Where the engines disagree on the distance of a gait that turns (a final heading beyond
    :data:`TURNING_DEG` on some engine) and each engine played one episode: a line saying that one episode
    cannot tell an engine difference from the spread of the heading, and how to measure it."""
    engines = report["backends"]
    heads = {e: num(report["metrics"][e].get("heading_error_deg")) for e in engines}
    if int(report.get("seeds") or 1) > 1:
        return []  # several episodes: the spread is measured (the "within twice the run-to-run spread" notes)
    if not any(h is not None and abs(h) > TURNING_DEG for h in heads.values()):
        return []
    vals = ", ".join(f"{e} {_fmt(h, 'deg')}" for e, h in heads.items())
    return [f"The gait turns (final heading {vals}): its forward distance depends on how far it turned, which "
            "small differences in contact change from one episode to the next, and one episode per engine cannot "
            "tell an engine difference from that spread; validate with --seeds 5 or more to compare the engines "
            "against it."]


def verdict(report: dict) -> list[str]:
    """Plain-words conclusions of a gait report (a list of sentences): agreement between the engines,
    diverged / flipped / fallen episodes, foot slip, and the friction and timestep sweeps."""
    out: list[str] = []
    engines = report["backends"]
    metrics = report["metrics"]
    rows = [r for r in report["comparison"] if not r.get("info")]
    if len(engines) > 1:
        out += agreement_lines(report, rows)
    for e in engines:
        m = metrics[e]
        ratio = num(m.get("slip_distance_ratio"))
        share = num(m.get("slip_share_mean"))
        eps = (report.get("episodes") or {}).get(e) or [m]
        n_flip, n_fell = sum(bool(x["flipped"]) for x in eps), sum(bool(x["fell"]) for x in eps)
        n_unstable = sum(bool(x.get("unstable")) for x in eps)
        if n_unstable:
            of = f" in {n_unstable} of {len(eps)} episodes" if len(eps) > 1 else ""
            out.append(f"On {e} the simulation diverged{of} (flagged unstable by the same checks as a run and "
                       "scored as a failure): those episodes' metrics are not physical.")
            if n_unstable == len(eps):
                continue
        of = f" in {n_flip} of {len(eps)} episodes" if len(eps) > 1 else ""
        if n_flip:
            out.append(f"On {e} the robot flipped over{of}.")
        elif n_fell:
            of = f" in {n_fell} of {len(eps)} episodes" if len(eps) > 1 else ""
            out.append(f"On {e} the body fell (dropped below half its start height){of}.")
        if n_flip == len(eps):
            continue  # slip per distance means nothing for a robot on its back
        if ratio is None:
            out.append(f"On {e} the robot barely moved, so foot slip cannot be set against distance.")
        elif ratio >= SLIP_RELIES:
            out.append(f"On {e} the gait's speed relies on foot sliding: each touching foot slid on average "
                       f"{ratio * 100:.0f} % of the distance the body travelled ({_fmt(share * 100 if share is not None else None, '%')} "
                       f"of stance time above {SLIP_SPEED_THRESHOLD} m/s).")
        elif ratio >= SLIP_NOTICEABLE:
            out.append(f"On {e} the feet slide noticeably: each slid on average {ratio * 100:.0f} % of the "
                       f"distance travelled ({_fmt(share * 100 if share is not None else None, '%')} of stance time slipping).")
        else:
            out.append(f"On {e} the feet mostly grip: slip is {ratio * 100:.0f} % of the distance travelled.")
    sweeps = report.get("sweeps") or {}
    for e, points in (sweeps.get("friction") or {}).items():
        if len(points) < 2:
            continue
        nominal = num(metrics[e]["distance_m"])
        lo, hi = points[0], points[-1]
        dlo, dhi = num(lo["distance_m"]), num(hi["distance_m"])
        if nominal is None or dlo is None or dhi is None:
            continue
        if dlo > max(nominal, dhi) + 0.05:
            out.append(f"On {e} the gait goes further on a slippery floor (friction x{lo['factor']:g}: "
                       f"{_fmt(dlo, 'm')} vs {_fmt(nominal, 'm')} nominal): it gains from sliding (feet that "
                       "drag or skate brake it less when grip is low).")
        elif nominal > 0.05 and dlo < 0.5 * nominal:
            out.append(f"On {e} the gait needs grip: at friction x{lo['factor']:g} it covers "
                       f"{_fmt(dlo, 'm')} ({dlo / nominal * 100:.0f} % of nominal).")
        else:
            out.append(f"On {e} the distance holds up from friction x{lo['factor']:g} to x{hi['factor']:g} "
                       f"({_fmt(dlo, 'm')} to {_fmt(dhi, 'm')}).")
        others = [num(p["distance_m"]) for p in points if p["factor"] != 1.0]
        if nominal > 0.05 and others and all(d is not None and d < PEAK_SHARE * nominal for d in others):
            out.append(f"On {e} the nominal distance is a peak: every other friction factor gives less "
                       f"({_fmt(min(others), 'm')} to {_fmt(max(others), 'm')} against {_fmt(nominal, 'm')}), "
                       "so the gait is tuned to this very floor.")
        if any(p.get("flipped") for p in points):
            bad = ", ".join(f"x{p['factor']:g}" for p in points if p.get("flipped"))
            out.append(f"On {e} the robot flips at friction {bad}.")
        if any(p.get("failure") == "unstable" for p in points):
            bad = ", ".join(f"x{p['factor']:g}" for p in points if p.get("failure") == "unstable")
            out.append(f"On {e} the simulation diverges at friction {bad}.")
    for e, points in (sweeps.get("timestep") or {}).items():
        if any(p.get("failure") == "unstable" for p in points):
            bad = ", ".join(f"{p['timestep'] * 1000:g} ms" for p in points if p.get("failure") == "unstable")
            out.append(f"On {e} the simulation diverges at timestep {bad}.")
        d = [num(p["distance_m"]) for p in points]
        d = [x for x in d if x is not None]
        if len(d) < 2:
            continue
        scale = max(abs(num(metrics[e]["distance_m"]) or 0.0), 0.1)
        change = (max(d) - min(d)) / scale
        steps = ", ".join(f"{p['timestep'] * 1000:g} ms: {_fmt(num(p['distance_m']), 'm')}" for p in points)
        if change > TIMESTEP_SENSITIVE:
            out.append(f"On {e} the result depends on the integrator step ({steps}; {change * 100:.0f} % change).")
        else:
            out.append(f"On {e} the result is converged in the timestep ({steps}).")
    return out


def run_verdict(runs_data: dict) -> list[str]:
    """Plain-words conclusions of the run-folder part of a report (a list of sentences)."""
    out = []
    for r in runs_data["runs"]:
        if r.get("evolved_with"):
            out.append(f"{r['name']} was evolved on {r['evolved_with']}.")
        for e, ratios in (r.get("slip_distance_ratio") or {}).items():
            ratio = ratios[0] if ratios else None
            fails = (r.get("failures") or {}).get(e) or [None]
            if ratio is None or not math.isfinite(ratio) or fails[0] is not None:
                continue
            if ratio >= SLIP_RELIES:
                out.append(f"{r['name']}: on {e} its best gait's score depends on sliding: its feet slip "
                           f"{ratio * 100:.0f} % of the distance it travels.")
        for e, reasons in (r.get("failures") or {}).items():
            for what in ("unstable", "flipped"):
                n = sum(x == what for x in reasons)
                if n:
                    word = "diverged (flagged unstable)" if what == "unstable" else "flipped over"
                    out.append(f"{r['name']}: {n} of its {r['k']} gait(s) {word} on {e} and are scored as failures.")
        for e, rho in r["spearman"].items():
            if rho is None:
                out.append(f"{r['name']}: rank correlation {r['reference']} vs {e} undefined ({r['k']} gait(s) or ties).")
                continue
            word = ("keeps its ordering" if rho >= 0.7 else "partly keeps its ordering" if rho >= 0.3
                    else "does not keep its ordering")
            out.append(f"{r['name']} (evolved on {r['origin']}): the ranking of its {r['k']} best gaits "
                       f"{word} on {e} (Spearman rho = {rho:.2f}).")
        best = {e: r["scores"][e][0] for e in r["scores"]}
        engines = r["origin"].split(",")
        if len(engines) > 1 and all(e in best for e in engines):
            vals = {e: best[e] for e in engines}
            hi = max(vals.values())
            kept = f" (the worse engine keeps {min(vals.values()) / hi * 100:.0f} % of the better)" if hi > 0 else ""
            out.append(f"{r['name']}: its best gait scores " + ", ".join(f"{v:.3f} on {e}" for e, v in vals.items())
                       + kept + ".")
        elif r["origin"] in best:
            home = best[r["origin"]]
            for e, v in best.items():
                if e != r["origin"]:
                    out.append(f"{r['name']}: its best gait scores {v:.3f} on {e} against {home:.3f} on "
                               f"{r['origin']} ({(v - home):+.3f}).")
    return out
