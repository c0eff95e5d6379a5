"""Checking a batch's episodes before the long work: every chunk of every file read once (CRC and
decompression), so a damaged file stops a tool before it starts, or, when asked, is left out and
listed at the end."""

from __future__ import annotations

import argparse
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from roar_lab.data.episode import EpisodeFormatError, EpisodeReader

SKIP_FLAG = "--skip-damaged"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DamagedEpisode:
    path: Path
    error: str  # the reader's message, which names the file


class DamagedEpisodesError(EpisodeFormatError):
    """Damaged episodes in a batch that was not asked to skip them; the message lists them all."""

    def __init__(self, damaged: Sequence[DamagedEpisode], remedy: str):
        self.damaged = list(damaged)
        lines = [f"{len(self.damaged)} damaged episode(s), nothing done "
                 f"({remedy} goes on without them):"]
        super().__init__("\n".join(lines + [f"  {episode.error}" for episode in self.damaged]))


def check_episode(path: Path) -> DamagedEpisode | None:
    """None when every chunk of the episode reads, else what is wrong with it."""
    try:
        with EpisodeReader(path) as reader:
            reader.verify()
    except EpisodeFormatError as error:
        return DamagedEpisode(Path(path), str(error))
    return None


def usable_episodes(paths: Sequence[Path], skip_damaged: bool, remedy: str = SKIP_FLAG
                    ) -> tuple[list[Path], list[DamagedEpisode]]:
    """(the episodes that read, the damaged ones); damaged ones raise `DamagedEpisodesError`
    unless `skip_damaged`. `remedy` is the option that skips them, named in the error."""
    damaged = [found for found in map(check_episode, paths) if found is not None]
    if damaged and not skip_damaged:
        raise DamagedEpisodesError(damaged, remedy)
    bad = {episode.path for episode in damaged}
    return [Path(path) for path in paths if Path(path) not in bad], damaged


def report_skipped(damaged: Sequence[DamagedEpisode]) -> None:
    """The warning at the end of a run that went on without damaged episodes."""
    if damaged:
        log.warning("\n".join([f"skipped {len(damaged)} damaged episode(s):"]
                              + [f"  {episode.error}" for episode in damaged]))


def add_skip_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(SKIP_FLAG, action="store_true",
                        help="go on without damaged episodes (a bad chunk CRC, data that does not "
                             "decompress, a truncated file) and list them at the end; without it "
                             "a damaged episode stops the run before any work")
