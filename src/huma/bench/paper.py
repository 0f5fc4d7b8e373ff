"""The paper's tables on our benchmark: Table 1's main comparison and the HUMA ablations.

Every table row is a ``Run``: a policy recipe on (a subsample of) one episode set. Runs are
keyed by their full recipe, so a row shared by two tables (θ = 0.8 is also the main table's
hybrid) runs once, and each run's per-episode JSONL lives in ``OUT/runs/<set>/<key>/`` where
``huma.bench.runner.evaluate`` writes it incrementally and resumes it. Tables are computed from
the rows sorted by episode order, so an interrupted-and-resumed benchmark prints the same
tables as an uninterrupted one (wall-clock columns such as ms per call aside).

Subsampling (``subsample``) keeps evenly spaced episodes, so every layout of a set stays
represented; each table says how many episodes its rows used.

Which reasoner each part uses:

* main table — ``vlm`` and ``huma`` with the shipped (or ``--reasoner``) reasoner, and ``huma``
  with the teacher as reasoner (the oracle upper bound);
* θ, timing, plan-length and trigger ablations — the teacher reasoner: it answers in about a
  millisecond, which is what lets the ablations fit the CPU budget, and it isolates the
  switching logic from the VLM's quality; timing uses the fixed 2.425 s latency (the paper's
  ms per call) and the measured one;
* modality ablation — the shipped reasoner (the teacher does not look at the image).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from huma.bench.run_record import policy_recipe, recipe_hash
from huma.bench.runner import PolicySpec
from huma.hybrid.settings import HybridSettings
from huma.hybrid.timing import PAPER_LATENCY_S
from huma.policies import policy_entry
from huma.reasoning.fuse import Modality

METRICS = ("SR", "SPL", "PSC", "H-Coll")
ROBOSENSE_NOTE = ("RoboSense = 0.4·SR + 0.3·SPL + 0.3·PSC, the RoboSense 2025 social-navigation track's score "
                  "(its Falcon baseline on Social-HM3D: 65.47; docs/benchmark.md).")


@dataclass(frozen=True)
class EpisodeSet:
    name: str  # short key used in table headers and folder names
    source: str  # built-in set name or episode file
    label: str


@dataclass(frozen=True)
class Run:
    """One table row's evaluation: a policy on ``limit`` evenly spaced episodes of a set."""

    spec: PolicySpec
    set_name: str
    limit: int | None = None
    world: tuple[tuple[str, object], ...] = ()  # WorldConfig overrides, e.g. (("rgb", True),)

    @property
    def key(self) -> str:
        """``<set>/<policy>-<hash of the recipe>``: equal recipes share one folder whatever their labels.

        The recipe is ``run_record.policy_recipe`` (with the digests of the weights the run loads,
        so a retrained checkpoint or reasoner never reuses the old weights' episodes) plus the
        subsample and the world overrides.
        """
        recipe = {**policy_recipe(self.spec), "limit": self.limit, "world": list(self.world)}
        return f"{self.set_name}/{self.spec.name}-{recipe_hash(recipe)}"


@dataclass(frozen=True)
class Table:
    """A named table: labelled rows (each a Run) and the columns to show."""

    name: str
    title: str
    rows: tuple[tuple[dict, Run], ...]  # (row header cells, run)
    columns: tuple[str, ...]
    note: str = ""


@dataclass(frozen=True)
class BenchSettings:
    """What the benchmark runs; ``quick`` shrinks everything for the demo and CI."""

    sets: tuple[EpisodeSet, ...]
    fast_policy: str = "rl"
    checkpoint: str | None = None
    reasoner: dict | None = field(default_factory=lambda: {"reasoner": "shipped"})  # None: no VLM rows
    vlm_episodes: int | None = 50  # vlm / shipped-reasoner rows per set (CPU VLM calls are slow)
    ablation_set: str = "val"
    ablation_episodes: int | None = 150
    modality_episodes: int | None = 30
    limit: int | None = None  # cap on every run (tests)


def subsample(episodes: list, n: int | None) -> list:
    """``n`` evenly spaced episodes (all when ``n`` is None or at least the set size)."""
    if n is None or n >= len(episodes):
        return list(episodes)
    step = len(episodes) / n
    return [episodes[int(k * step)] for k in range(n)]


def _cap(n: int | None, limit: int | None) -> int | None:
    if limit is None:
        return n
    return limit if n is None else min(n, limit)


def _learned_kwargs(s: BenchSettings) -> dict:
    """The fast policy's own settings: a learned one is deterministic, so runs resume reproducibly."""
    if not policy_entry(s.fast_policy).learned:
        return {}
    return {"deterministic": True, **({"checkpoint": s.checkpoint} if s.checkpoint else {})}


def _fast_kwargs(s: BenchSettings) -> dict:
    """The hybrid's fast-policy settings (the fast policy is named where it is not the default)."""
    named = {} if s.fast_policy == HybridSettings.fast_policy else {"fast_policy": s.fast_policy}
    return {**named, **_learned_kwargs(s)}


def fast_spec(s: BenchSettings) -> PolicySpec:
    return PolicySpec(s.fast_policy, _learned_kwargs(s), label=s.fast_policy)


# the settings the ablations vary: left out where equal to the default, so equal rules share one run
HUMA_DEFAULTS = {key: getattr(HybridSettings, key) for key in ("theta", "window", "plan_length", "timing")}


def huma_spec(s: BenchSettings, label: str, reasoner: dict, **settings) -> PolicySpec:
    settings = {k: v for k, v in settings.items() if HUMA_DEFAULTS.get(k, object()) != v}
    return PolicySpec("huma", {**_fast_kwargs(s), **reasoner, **settings}, label=label)


TEACHER = {"reasoner": "teacher"}


def main_table(s: BenchSettings) -> Table:
    """Table 1's shape: baselines, the fast policy, the reasoner alone, the hybrids, the teacher."""
    specs: list[tuple[PolicySpec, bool]] = []  # (spec, uses the shipped reasoner)
    for name in ("astar", "orca"):
        specs.append((PolicySpec(name, {}, label=name), False))
    if s.fast_policy not in ("astar", "orca", "teacher"):
        specs.append((fast_spec(s), False))
    if s.reasoner is not None:
        specs.append((PolicySpec("vlm", dict(s.reasoner), label="vlm"), s.reasoner != TEACHER))
        if s.reasoner != TEACHER:
            specs.append((huma_spec(s, "huma", s.reasoner), True))
    specs.append((huma_spec(s, "huma (teacher reasoner)", TEACHER), False))
    specs.append((PolicySpec("teacher", {}, label="teacher"), False))
    rows = []
    for spec, slow in specs:
        for es in s.sets:
            rows.append(({"method": spec.display, "set": es.name},
                         Run(spec, es.name, _cap(s.vlm_episodes if slow else None, s.limit))))
    note = "" if s.reasoner is None or s.reasoner == TEACHER or s.vlm_episodes is None else (
        f"Rows with a shipped reasoner (vlm: the general one, n-action plans; huma: the hybrid's, one action "
        f"per call) use {s.vlm_episodes} evenly spaced episodes per set.")
    if s.reasoner == TEACHER:
        note = "Run with --reasoner teacher: the vlm row is the teacher replanning every n steps."
    note = " ".join(filter(None, (note, ROBOSENSE_NOTE)))
    return Table("main", "Main table (the shape of HUMA's Table 1)", tuple(rows), (), note)


ROUTE_CHECKPOINT = "small-route"
ROUTE_WORLD = (("route", "known"),)
"""The route rows run with the known map's route, as A* has it (``WorldConfig.route``)."""


def route_table(s: BenchSettings) -> Table:
    """The main table's navigation rows with huma's route policy (docs/rl.md, "The route policy"):
    A* (the same map knowledge), the route follower (A*'s steering on the route sensor), the
    route-following RL policy, and the hybrid on it with the teacher reasoner."""
    route_rl = {"checkpoint": ROUTE_CHECKPOINT, "deterministic": True}
    specs = [PolicySpec("astar", {}, label="astar"), PolicySpec("route", {}, label="route follower"),
             PolicySpec("rl", route_rl, label="rl (route)"),
             PolicySpec("huma", {**route_rl, **TEACHER}, label="huma on rl (route), teacher reasoner")]
    rows = tuple(({"method": spec.display, "set": es.name},
                  Run(spec, es.name, _cap(None, s.limit), () if spec.name == "astar" else ROUTE_WORLD))
                 for spec in specs for es in s.sets)
    return Table("route", "The route policy (known map), beside A*", rows, (),
                 "Beyond the paper: the fast policy reads the route on the known map (docs/rl.md). "
                 + ROBOSENSE_NOTE)


def _ablation(s: BenchSettings, name: str, title: str, items, columns, n, note) -> Table:
    rows = tuple((head, Run(spec, s.ablation_set, _cap(n, s.limit), world)) for head, spec, world in items)
    return Table(name, title, rows, columns, note)


THETA_WINDOW = 20


def theta_table(s: BenchSettings) -> Table:
    """θ over the paper's five values, at W = 20 so that each θ is a different rule.

    PSC_W takes the values k/W; at the default W = 5 the five θ collapse to two rules
    (0.70-0.80 fire at PSC_W ≤ 0.6, 0.85-0.90 at ≤ 0.8). At W = 20 they fire after 7, 6, 5, 4
    and 3 non-compliant steps in the window. The default (W = 5, θ = 0.8) is the last row.
    """
    items = [({"W": str(THETA_WINDOW), "θ": f"{t:.2f}"},
              huma_spec(s, f"huma W={THETA_WINDOW} theta={t:.2f}", TEACHER, theta=t, window=THETA_WINDOW), ())
             for t in (0.70, 0.75, 0.80, 0.85, 0.90)]
    items.append(({"W": "5", "θ": "0.80"}, huma_spec(s, "huma freeze", TEACHER), ()))
    return _ablation(s, "theta", "Ablation: PSC_W switch threshold θ", items,
                     ("W", "θ", *METRICS, "VLM calls", "VLM steps %"), s.ablation_episodes,
                     f"teacher reasoner, freeze; W = {THETA_WINDOW} so that the five θ are five different rules "
                     "(at W = 5 they collapse to two); the last row is the default W = 5, θ = 0.8")


def timing_table(s: BenchSettings) -> Table:
    items = [({"timing": "freeze", "latency": "–"}, huma_spec(s, "huma freeze", TEACHER), ())]
    for latency in (f"fixed:{PAPER_LATENCY_S}", "measured"):
        for mode in ("pause", "realistic"):
            items.append(({"timing": mode, "latency": latency},
                          huma_spec(s, f"huma {mode} {latency}", TEACHER, timing=mode, latency=latency), ()))
    if s.reasoner is not None and s.reasoner != TEACHER:
        for mode in ("pause", "realistic"):
            items.append(({"timing": mode, "latency": "measured (shipped reasoner)"},
                          huma_spec(s, f"huma {mode} measured shipped", s.reasoner, timing=mode, latency="measured"),
                          ()))
    return _ablation(s, "timing", "Ablation: time mode during VLM inference", items,
                     ("timing", "latency", *METRICS, "VLM calls", "VLM steps %"), s.ablation_episodes,
                     "teacher reasoner unless noted; θ = 0.8")


def modality_table(s: BenchSettings) -> Table | None:
    """None without an image reasoner (the teacher does not look at the image)."""
    if s.reasoner is None or s.reasoner == TEACHER:
        return None
    items = [({"input": m.value}, huma_spec(s, f"huma {m.value}", s.reasoner, modality=m.value),
              (("rgb", True),) if m.needs_rgb else ()) for m in Modality]
    return _ablation(s, "modality", "Ablation: reasoner input setting", items,
                     ("input", "SR", "H-Coll", "SPL", "ms/call", "VLM calls"), s.modality_episodes,
                     "the hybrid's shipped reasoner (trained on depth_jet_arrow only), freeze, θ = 0.8")


def plan_length_table(s: BenchSettings) -> Table:
    items = [({"n": str(n)}, huma_spec(s, f"huma n={n}", TEACHER, plan_length=n), ()) for n in (1, 2, 4, 8)]
    return _ablation(s, "plan_length", "Ablation: plan length n", items,
                     ("n", *METRICS, "VLM calls", "VLM steps %"), s.ablation_episodes, "teacher reasoner, freeze")


PAPER_TRIGGER = {"stuck_turns": "off", "stuck_steps": "off"}


def trigger_table(s: BenchSettings) -> Table:
    """The person trigger (PSC_W or distance), each with and without huma's stuck trigger."""
    items = []
    for label, kw in (("PSC_W < 0.80 (W = 5)", {}),
                      ("closest human < 1.0 m", {"trigger": "distance", "trigger_radius": 1.0}),
                      ("closest human < 1.5 m", {"trigger": "distance", "trigger_radius": 1.5})):
        for stuck, extra in (("yes", {}), ("no", PAPER_TRIGGER)):
            name = "huma freeze" if not kw and not extra else f"huma {label} stuck={stuck}"
            items.append(({"trigger": label, "stuck trigger": stuck}, huma_spec(s, name, TEACHER, **kw, **extra), ()))
    return _ablation(s, "trigger", "Ablation: trigger", items,
                     ("trigger", "stuck trigger", *METRICS, "VLM calls", "VLM steps %"), s.ablation_episodes,
                     "teacher reasoner, freeze; the stuck trigger (huma, beyond the paper; PSC_W without it is the "
                     "paper's rule) also asks the reasoner after a full circle "
                     "turned in place or 40 steps without getting closer to the goal (docs/hybrid.md)")


LATENCY_SWEEP_S = (0.0, 1.0, PAPER_LATENCY_S, 5.0)
LATENCY_MODES = ("pause", "realistic", "async")


def latency_table(s: BenchSettings) -> Table:
    """SR and H-Coll against a fixed latency for every timing mode (freeze: one row, it ignores
    the latency), with the teacher reasoner on the ablation episodes and, when the benchmark has
    one, the shipped reasoner on ``vlm_episodes`` of them. The ``fixed:`` latency is imposed on
    either reasoner, so the sweep measures the timing modes, not the machine."""
    reasoners = [("teacher", TEACHER, s.ablation_episodes)]
    if s.reasoner is not None and s.reasoner != TEACHER:
        reasoners.append(("shipped", s.reasoner, _cap(s.vlm_episodes, s.ablation_episodes)))
    rows = []
    for name, reasoner, n in reasoners:
        label = "" if name == "teacher" else f" {name}"
        freeze = huma_spec(s, "huma freeze" + label, reasoner)
        rows.append(({"reasoner": name, "timing": "freeze", "latency s": "–"}, freeze, n))
        for latency in LATENCY_SWEEP_S:
            for mode in LATENCY_MODES:
                spec = huma_spec(s, f"huma {mode} fixed:{latency:g}{label}", reasoner, timing=mode,
                                 latency=f"fixed:{latency:g}")
                rows.append(({"reasoner": name, "timing": mode, "latency s": f"{latency:g}"}, spec, n))
    runs = tuple((head, Run(spec, s.ablation_set, _cap(n, s.limit), ())) for head, spec, n in rows)
    return Table("latency", "Latency sweep: SR and H-Coll against the reasoner's latency", runs,
                 ("reasoner", "timing", "latency s", *METRICS, "VLM calls", "VLM steps %"),
                 "fixed latencies imposed on the reasoner; freeze ignores the latency; async is huma's deployable "
                 "mode (docs/hybrid.md, *Async timing*)")


ABLATIONS = ("theta", "timing", "modality", "plan_length", "trigger")
OPT_IN_TABLES = ("latency",)
"""Tables ``huma bench`` runs only when ``--tables`` names them (the sweep is 26 runs)."""


def all_tables(s: BenchSettings, only: tuple[str, ...] | None = None) -> list[Table]:
    makers = {"main": main_table, "route": route_table, "theta": theta_table, "timing": timing_table, "modality": modality_table,
              "plan_length": plan_length_table, "trigger": trigger_table, "latency": latency_table}
    tables = [makers[name](s) for name in (only or [m for m in makers if m not in OPT_IN_TABLES])]
    return [t for t in tables if t is not None]


def summary_cells(summary: dict) -> dict:
    """Table cells from a ``runner.summarize`` dict."""
    share = summary.get("vlm_step_share")
    return {
        **{m: summary.get(m) for m in METRICS},
        "RoboSense": summary.get("RoboSense"),
        "episodes": summary.get("episodes"),
        "VLM calls": summary.get("vlm_calls"),
        "VLM steps %": None if share is None else 100.0 * share,
        "ms/call": summary.get("vlm_ms_per_call"),
        "fallbacks": summary.get("vlm_fallbacks"),
    }


def render_main(table: Table, sets: tuple[EpisodeSet, ...], cells: dict[str, dict]) -> tuple[list[dict], list[str]]:
    """One row per method, one block of SR / SPL / PSC / H-Coll / RoboSense (+ episodes, VLM steps %) per set."""
    by_method: dict[str, dict] = {}
    for head, run in table.rows:
        row = by_method.setdefault(head["method"], {"method": head["method"]})
        c = cells[run.key]
        for m in (*METRICS, "RoboSense", "episodes", "VLM steps %"):
            row[f"{head['set']} {m}"] = c.get(m)
    columns = ["method"] + [f"{es.name} {m}" for es in sets
                            for m in (*METRICS, "RoboSense", "VLM steps %", "episodes")]
    return list(by_method.values()), columns


def render_ablation(table: Table, cells: dict[str, dict]) -> tuple[list[dict], list[str]]:
    rows = [{**head, **cells[run.key]} for head, run in table.rows]
    return rows, [*table.columns, "episodes"]
