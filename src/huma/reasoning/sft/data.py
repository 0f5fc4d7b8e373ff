"""SFT dataset files: huma's LLaVA-style messages JSONL + PNG, and SNEI / MUSON-style loaders.

huma schema, one JSON object per line of ``<split>.jsonl`` (paths relative to that file)::

    {"id": "s0003-e001-t0042-action",          # unique
     "scene": "procgen:office:3",              # splits are by scene (no scene in two splits)
     "task": "action",                         # perception|prediction|reasoning|action|explanation|full
     "image": "images/s0003-e001-t0042.png",   # the fused image the reasoner sees
     "rgb": "images/s0003-e001-t0042_rgb.png", # optional raw RGB frame
     "telemetry": {"goal_distance_m": 3.2, "goal_angle_rad": -0.4, "closest_human_m": 1.1},
     "n_actions": 8,
     "plan": ["FORWARD", "LEFT", ...],         # the teacher's plan (all tasks of one moment share it)
     "switch": true,                           # would the PSC switch fire at this moment?
     "messages": [                             # what the model is trained on
        {"role": "system", "content": [{"type": "text", "text": "..."}]},
        {"role": "user", "content": [{"type": "image", "image": "images/....png"}, {"type": "text", "text": "..."}]},
        {"role": "assistant", "content": [{"type": "text", "text": "[FORWARD] [LEFT] ..."}]}]}

Only ``id``, ``image`` and ``messages`` (system optional, then user, then assistant) are
required; the loaders below produce the same ``Sample`` from the two public dataset styles.
A malformed line raises ``DatasetError`` naming the file and the line number.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from huma.actions import Action
from huma.errors import HumaError
from huma.reasoning.prompt import Task


class DatasetError(HumaError, ValueError):
    """A dataset file does not follow its schema; the message names file and line."""


@dataclass(frozen=True)
class Sample:
    id: str
    image: Path  # absolute
    system: str
    user: str
    answer: str
    task: Task = Task.ACTION
    plan: tuple[Action, ...] | None = None
    scene: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def load_image(self) -> np.ndarray:
        """RGB uint8 (H, W, 3)."""
        import cv2

        bgr = cv2.imread(str(self.image), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DatasetError(f"{self.image}: cannot read image (sample {self.id})")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def _text_of(content: Any) -> str:
    if isinstance(content, str):
        return content
    if isinstance(content, list):
        return "".join(p.get("text", "") for p in content if isinstance(p, dict) and p.get("type") == "text")
    raise TypeError("content must be a string or a list of parts")


def _parse_record(record: Any, root: Path) -> Sample:
    if not isinstance(record, dict):
        raise TypeError("expected a JSON object")
    messages = record["messages"]
    roles = [m["role"] for m in messages]
    if roles not in (["system", "user", "assistant"], ["user", "assistant"]):
        raise ValueError(f"messages roles must be [system,] user, assistant; got {roles}")
    by_role = {m["role"]: m for m in messages}
    plan = record.get("plan")
    unknown = [name for name in plan or [] if name not in Action.__members__]
    if unknown:
        raise ValueError(f"plan: unknown action {unknown[0]!r}, expected one of {', '.join(Action.__members__)}")
    return Sample(
        id=str(record["id"]),
        image=(root / record["image"]).resolve(),
        system=_text_of(by_role["system"]["content"]) if "system" in by_role else "",
        user=_text_of(by_role["user"]["content"]),
        answer=_text_of(by_role["assistant"]["content"]),
        task=Task(record.get("task", "action")),
        plan=tuple(Action[name] for name in plan) if plan is not None else None,
        scene=str(record.get("scene", "")),
        meta={k: v for k, v in record.items() if k not in ("id", "image", "messages", "task", "plan", "scene")},
    )


def _json_lines(path: Path) -> Iterator[tuple[int, Any]]:
    with path.open(encoding="utf-8") as f:
        for number, line in enumerate(f, start=1):
            if not line.strip():
                continue
            try:
                yield number, json.loads(line)
            except json.JSONDecodeError as exc:
                raise DatasetError(f"{path}:{number}: not valid JSON ({exc.msg})") from None


def load_jsonl(path: str | Path) -> list[Sample]:
    """Read a huma ``<split>.jsonl``; image paths resolve relative to the file."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: no such dataset file")
    samples = []
    for number, record in _json_lines(path):
        try:
            samples.append(_parse_record(record, path.parent))
        except (KeyError, TypeError, ValueError) as exc:
            detail = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
            raise DatasetError(f"{path}:{number}: {detail}") from None
    return samples


def sample_record(sample: Sample, root: Path) -> dict[str, Any]:
    """The JSON object of one sample, image path relative to ``root``."""
    image = sample.image.relative_to(root.resolve()).as_posix()
    record: dict[str, Any] = {"id": sample.id, "scene": sample.scene, "task": sample.task.value, "image": image}
    record.update(sample.meta)
    if sample.plan is not None:
        record["plan"] = [a.name for a in sample.plan]
    record["messages"] = [
        {"role": "system", "content": [{"type": "text", "text": sample.system}]},
        {"role": "user", "content": [{"type": "image", "image": image}, {"type": "text", "text": sample.user}]},
        {"role": "assistant", "content": [{"type": "text", "text": sample.answer}]},
    ]
    return record


def write_jsonl(samples: Iterable[Sample], path: str | Path, append: bool = False) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a" if append else "w", encoding="utf-8") as f:
        for s in samples:
            f.write(json.dumps(sample_record(s, path.parent), ensure_ascii=False) + "\n")


# --- public dataset styles ---------------------------------------------------------------------------

SNEI_ACTION_MAP = {
    # Assumed free-text decisions of SNEI's action answers -> huma plan tokens. SNEI "stop" means
    # halting for people, which huma calls PAUSE (STOP is reserved for arriving at the goal).
    "move forward": (Action.FORWARD,), "go forward": (Action.FORWARD,), "go straight": (Action.FORWARD,),
    "keep going": (Action.FORWARD,), "turn left": (Action.LEFT,), "veer left": (Action.LEFT, Action.FORWARD),
    "move left": (Action.LEFT, Action.FORWARD), "turn right": (Action.RIGHT,),
    "veer right": (Action.RIGHT, Action.FORWARD), "move right": (Action.RIGHT, Action.FORWARD),
    "move back": (Action.BACKWARD,), "back up": (Action.BACKWARD,), "slow down": (Action.PAUSE, Action.FORWARD),
    "wait": (Action.PAUSE,), "yield": (Action.PAUSE,), "stop": (Action.PAUSE,),
}  # fmt: skip

MUSON_ACTION_MAP = {
    # MUSON's six decisions -> huma plan tokens; "Stop" is a halt among people, i.e. PAUSE.
    "move forward": (Action.FORWARD,),
    "forward-left": (Action.LEFT, Action.FORWARD),
    "forward-right": (Action.RIGHT, Action.FORWARD),
    "turn left": (Action.LEFT,),
    "turn right": (Action.RIGHT,),
    "stop": (Action.PAUSE,),
}
MUSON_FIELDS = {Task.PERCEPTION: "perception", Task.PREDICTION: "prediction", Task.REASONING: "reasoning",
                Task.EXPLANATION: "explanation"}  # fmt: skip


def map_action_text(text: str, table: dict[str, tuple[Action, ...]]) -> tuple[Action, ...] | None:
    """The plan of the first (longest) phrase of ``table`` found in ``text``; None if none matches."""
    lowered = re.sub(r"[\s_]+", " ", text.lower())
    best: tuple[int, int, tuple[Action, ...]] | None = None
    for phrase, plan in table.items():
        at = lowered.find(phrase)
        if at >= 0 and (best is None or (at, -len(phrase)) < (best[0], best[1])):
            best = (at, -len(phrase), plan)
    return best[2] if best else None


def _records(path: Path) -> Iterator[tuple[int, Any]]:
    """(number, record) from a JSON array file (number = record index from 1) or a JSONL file (line)."""
    if path.suffix == ".json":
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise DatasetError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
        if not isinstance(data, list):
            raise DatasetError(f"{path}:1: expected a JSON array of records")
        yield from ((i, r) for i, r in enumerate(data, start=1))
    else:
        yield from _json_lines(path)


def load_snei(path: str | Path, system: str = "") -> list[Sample]:
    """SNEI-style LLaVA conversations (assumed schema, the public files were not available)::

        {"id": "...", "image": "rel/path.jpg", "category": "perception|prediction|reasoning|action|explanation",
         "conversations": [{"from": "human", "value": "<image>\\nQuestion"}, {"from": "gpt", "value": "Answer"}, ...]}

    One sample per human/gpt pair (ids get ``-<k>``). ``category`` defaults to ``reasoning``.
    Action answers are mapped with ``SNEI_ACTION_MAP`` into plan tokens (unmapped ones keep the
    text and no plan). In ``.json`` files the "line" in errors is the record number.
    """
    path = Path(path)
    samples = []
    for number, rec in _records(path):
        try:
            task = Task(rec.get("category", "reasoning"))
            turns = rec["conversations"]
            pairs = list(zip(turns[0::2], turns[1::2]))
            if not pairs or any(h["from"] != "human" or g["from"] != "gpt" for h, g in pairs):
                raise ValueError("conversations must alternate human / gpt turns")
            for k, (human, gpt) in enumerate(pairs):
                answer = str(gpt["value"])
                plan = map_action_text(answer, SNEI_ACTION_MAP) if task is Task.ACTION else None
                samples.append(Sample(
                    id=f"{rec['id']}-{k}", image=(path.parent / rec["image"]).resolve(), system=system,
                    user=str(human["value"]).replace("<image>", "").strip(), task=task, plan=plan,
                    answer=" ".join(a.token for a in plan) if plan else answer, scene=str(rec.get("scene", rec["id"])),
                ))  # fmt: skip
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            detail = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
            raise DatasetError(f"{path}:{number}: {detail}") from None
    return samples


def load_muson(path: str | Path, system: str = "") -> list[Sample]:
    """MUSON-style five-step records (assumed schema, the dataset card was not readable here)::

        {"id": "...", "image": "rel/path.jpg", "perception": "...", "prediction": "...", "reasoning": "...",
         "decision": "Move Forward|Forward-Left|Forward-Right|Turn Left|Turn Right|Stop", "explanation": "...",
         "static_constraints": "..." (optional, prefixed to the perception answer)}

    Each record yields one sample per present text field plus one ``action`` sample whose answer
    is the decision mapped with ``MUSON_ACTION_MAP``.
    """
    path = Path(path)
    questions = {Task.PERCEPTION: "Describe the people and obstacles you see.",
                 Task.PREDICTION: "Predict where the nearby people will move.",
                 Task.REASONING: "Reason about how to move while respecting social norms.",
                 Task.EXPLANATION: "Explain why the decision is appropriate.",
                 Task.ACTION: "Give the next action tokens."}  # fmt: skip
    samples = []
    for number, rec in _records(path):
        try:
            image = (path.parent / rec["image"]).resolve()
            plan = map_action_text(str(rec["decision"]), MUSON_ACTION_MAP)
            if plan is None:
                raise ValueError(f"decision {rec['decision']!r} is not one of {sorted(MUSON_ACTION_MAP)}")
            answers = {task: str(rec[key]) for task, key in MUSON_FIELDS.items() if rec.get(key)}
            if rec.get("static_constraints") and Task.PERCEPTION in answers:
                answers[Task.PERCEPTION] = f"{rec['static_constraints']} {answers[Task.PERCEPTION]}"
            answers[Task.ACTION] = " ".join(a.token for a in plan)
            for task, answer in answers.items():
                samples.append(Sample(
                    id=f"{rec['id']}-{task.value}", image=image, system=system, user=questions[task],
                    answer=answer, task=task, plan=plan, scene=str(rec.get("scene", rec["id"])),
                ))  # fmt: skip
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            detail = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
            raise DatasetError(f"{path}:{number}: {detail}") from None
    return samples


LOADERS = {"huma": load_jsonl, "snei": load_snei, "muson": load_muson}


def load_dataset(path: str | Path, style: str = "huma") -> list[Sample]:
    if style not in LOADERS:
        raise DatasetError(f"dataset style: expected one of {sorted(LOADERS)}, got {style!r}")
    return LOADERS[style](path)
