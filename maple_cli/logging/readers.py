"""Readers over a run's episode logs (`<run>/episodes/segment_*.mcap`), through the salvage
reader, so that damaged and unclosed segments give what they hold plus a warning."""

from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from maple_cli.logging.mcap_log import SEGMENT_GLOB
from maple_cli.logging.salvage import MAGIC, Message, Salvage, salvage

MODES = ("train", "eval")


def episodes_dir(run: Path) -> Path:
    """A run folder's episodes folder (or `run` itself when it is one)."""
    run = Path(run)
    return run if run.name == "episodes" or not (run / "episodes").is_dir() else run / "episodes"


def segment_paths(run: Path) -> list[Path]:
    """The run's segments, oldest epoch first."""
    return sorted(episodes_dir(run).glob(SEGMENT_GLOB))


def is_closed(path: Path) -> bool:
    """Cheap check that a segment was closed: it ends with the MCAP magic."""
    try:
        with open(path, "rb") as f:
            f.seek(0, 2)
            if f.tell() < 2 * len(MAGIC):
                return False
            f.seek(-len(MAGIC), 2)
            return f.read() == MAGIC
    except OSError:
        return False


@dataclass
class Episodes:
    episodes: list[dict] = field(default_factory=list)
    """EpisodeSummary messages in log order, each with `segment` (file name) added."""
    segments: list[Salvage] = field(default_factory=list)

    @property
    def warnings(self) -> list[str]:
        """One line per segment that was damaged or not closed (the last one of a run that
        is still going or was killed is normally unclosed)."""
        return [s.summary() for s in self.segments if s.damaged]


def iter_messages(
    run: Path, topics: Collection[str] | None = None
) -> Iterator[tuple[Salvage, Message]]:
    """Every readable message of every segment, oldest segment first."""
    for path in segment_paths(run):
        s = salvage(path, topics)
        for m in s.messages:
            yield s, m


def read_episodes(run: Path, modes: Collection[str] = MODES) -> Episodes:
    """The episode summaries of a run's logs, in the order they were logged."""
    topics = {f"/{m}/episode" for m in modes}
    out = Episodes()
    for path in segment_paths(run):
        s = salvage(path, topics)
        out.segments.append(s)
        for m in s.messages:
            out.episodes.append({**m.data, "segment": path.name})
    return out


def read_calls(run: Path, modes: Collection[str] = MODES) -> list[dict]:
    """The primitive-call messages of a run's logs, in the order they were logged."""
    topics = {f"/{m}/call" for m in modes}
    return [m.data for _, m in iter_messages(run, topics)]
