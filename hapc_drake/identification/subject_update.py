"""Write identified muscle parameters into a subject file: create it if absent (from the
bundled pilot's muscles, so every bundled scenario runs with it), replace only the identified
fields of one channel, keep every other muscle (and the channel's joint, direction, model
muscle, recruitment and cap) untouched, back up the old file first (one `<file>.bak`, the
version before the last write), and validate before anything is written."""

from __future__ import annotations

import contextlib
import dataclasses as dc
import math
import os
import shutil
from datetime import datetime
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from hapc_drake.cli.common import one_line
from hapc_drake.config.data_files import models_dir
from hapc_drake.config.subject import SIDES, MuscleParams, Subject, channel_group, load_subject
from hapc_drake.config.subject import validate_subject as _validate_subject
from hapc_drake.config.typed_yaml import ConfigError, clipped, short
from hapc_drake.identification.model import MUSCLE_FIELDS

# Mapping of a new channel to the multibody model (and our recruitment assumption, README).
GROUPS = {
    "quadriceps": {"joint": "knee", "direction": "extensor", "model_muscle": "vasti",
                   "recruitment": 0.15},
    "hamstrings": {"joint": "knee", "direction": "flexor", "model_muscle": "bifemsh",
                   "recruitment": 0.8},
    "hip_flexor": {"joint": "hip", "direction": "flexor", "model_muscle": "iliopsoas",
                   "recruitment": 0.25},
    "hip_extensor": {"joint": "hip", "direction": "extensor", "model_muscle": "glut_max",
                     "recruitment": 0.25},
}
DEFAULT_PW_CAP_US = 800.0
FALLBACK_BETA = 0.176  # mean of Table I's four muscles (the pilot file's hip muscles)


def channel_problem(channel: str) -> str | None:
    """Why `channel` cannot be a new subject-file entry, or None if it can."""
    group, _, side = channel.rpartition("_")
    if side not in SIDES or not group:
        return "a channel name ending in _r or _l (e.g. quadriceps_r)"
    if group not in GROUPS:
        return f"<muscle>_<r|l> with <muscle> one of {sorted(GROUPS)}"
    return None


def pilot_subject() -> Subject:
    """The bundled pilot subject (Table I; its hip muscles the mean of Table I)."""
    return load_subject(models_dir() / "subjects" / "pilot.yaml")


def pilot_entry(channel: str) -> MuscleParams | None:
    """The bundled pilot subject's entry for this channel (Table I), if it has one."""
    return pilot_subject().muscles.get(channel)


def base_entry(channel: str, subject_file: Path | None) -> tuple[MuscleParams, str]:
    """The entry the fit starts from and updates, and where it came from: the subject file's
    own, else a new one (mapping from the channel name; FES values from the pilot's Table I
    entry for the same channel as starting values, β included)."""
    if subject_file is not None and Path(subject_file).is_file():
        existing = load_subject(Path(subject_file)).muscles.get(channel)
        if existing is not None:
            return existing, f"{subject_file}, muscles.{channel}"
    problem = channel_problem(channel)
    if problem is not None:
        where = subject_file if subject_file is not None else "--muscle"
        raise ConfigError(where, f"muscles.{clipped(channel, 60)}", f"not in the file, and a "
                          f"new entry needs {problem} (got {short(channel)})")
    mapping = GROUPS[channel_group(channel)]
    pilot = pilot_entry(channel)
    if pilot is not None:
        base = dc.replace(pilot, **mapping, pw_cap_us=DEFAULT_PW_CAP_US)
        return base, f"the bundled pilot subject's {channel} (Table I)"
    return (dc.replace(MuscleParams(), **mapping, beta=FALLBACK_BETA,
                       pw_cap_us=DEFAULT_PW_CAP_US), "the mean of Table I")


def rounded(muscle: MuscleParams) -> MuscleParams:
    """Identified fields rounded for the file: pulse widths to 0.1 µs, T_e to 0.1 ms (it may
    be ~0, the first-order law), the rest to 4 significant digits (below their uncertainty)."""
    def sig(x: float, digits: int = 4) -> float:
        if x == 0 or not math.isfinite(x):
            return float(x)
        return float(round(x, digits - 1 - int(math.floor(math.log10(abs(x))))))

    values = {}
    for name in MUSCLE_FIELDS:
        x = float(getattr(muscle, name))
        values[name] = (round(x, 1) if name.endswith("_us") else round(x, 4) + 0.0
                        if name == "t_e_s" else sig(x))
    return dc.replace(muscle, **values)


@dc.dataclass(frozen=True)
class Update:
    """What `update_subject` did."""

    file: Path
    backup: Path | None     # None when the file was created
    muscle: MuscleParams    # the entry as written


def backup_path(file: Path) -> Path:
    """The one backup of a subject file: `<file>.bak`, beside the file a symlink leads to."""
    real = Path(os.path.realpath(file))
    return real.with_name(f"{real.name}.bak")


def _back_up(real: Path) -> Path:
    """Copy `real` to its `backup_path`, replacing the previous backup (via a temporary file,
    so a failed copy leaves the old backup whole)."""
    backup = backup_path(real)
    tmp = backup.with_name(f".{backup.name}.tmp-{os.getpid()}")
    try:
        shutil.copy2(real, tmp)
        os.replace(tmp, backup)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    return backup


def new_subject(file: Path) -> tuple[Subject, list[str]]:
    """What a new subject file starts from, and its header comments: named after the file,
    placeholder anthropometrics, the bundled pilot's muscles until each is identified."""
    header = [f"# Subject {file.stem}: created by hapc identify. mass_kg, height_m, sex and "
              "age_years are placeholders: edit them.",
              "# The muscles start as the bundled pilot's (Table I; hips the mean of Table I) "
              "so that every bundled scenario runs;",
              "# only those a dated line below names were identified.",
              "# Units: pulse widths µs, times s; mu_min and beta dimensionless."]
    return Subject(name=file.stem, muscles=dict(pilot_subject().muscles)), header


def update_subject(file: Path | str, channel: str, muscle: MuscleParams,
                   note: str = "") -> Update:
    """Put the identified fields of `muscle` (rounded) at muscles.<channel> of `file`;
    everything else stays. A channel already in the file keeps its joint, direction,
    model_muscle, recruitment and pw_cap_us; a new channel gets `muscle` whole.

    A new file starts from `new_subject` (the pilot's muscles; `muscle` replaces the
    channel's whole). An existing file is read and validated first (a broken one is refused,
    untouched), then copied to `<file>.bak` (replacing the previous backup: one per file); the
    new content is validated, written to a temporary file beside it (with its permissions)
    and moved into place, then read back. A symlink is written through: the file it points to
    is updated and backed up beside itself.
    """
    file = Path(file)
    real = file.resolve() if file.is_symlink() else file  # a link stays, to the updated file
    if file.exists():
        subject = load_subject(file)
        header = _leading_comments(file)
        existing = subject.muscles.get(channel)
        if existing is not None:
            muscle = dc.replace(existing, **{n: getattr(muscle, n) for n in MUSCLE_FIELDS})
    else:
        subject, header = new_subject(file)
    muscle = rounded(muscle)
    muscles = dict(subject.muscles)
    muscles[channel] = muscle
    new = dc.replace(subject, muscles=muscles)
    _validate_subject(new, file)
    stamp = datetime.now().strftime("%Y-%m-%d %H:%M:%S")
    line = f"# {stamp}: hapc identify wrote muscles.{channel}" + (f" ({note})" if note else "")
    header.append(one_line(line))  # a comment line, whatever the note holds
    text = "\n".join(header) + "\n" + yaml_dump_typed(new)
    backup = _back_up(real) if real.exists() else None
    real.parent.mkdir(parents=True, exist_ok=True)
    tmp = real.with_name(f".{real.name}.tmp-{os.getpid()}")
    tmp.write_text(text, encoding="utf-8")
    if backup is not None:
        shutil.copymode(real, tmp)
    os.replace(tmp, real)
    written = load_subject(file).muscles[channel]
    if written != muscle:  # would be a bug in the dump/load pair; say so loudly
        raise ConfigError(file, f"muscles.{channel}", f"read back as {written}, wrote {muscle}")
    return Update(file, backup, muscle)


def _leading_comments(file: Path) -> list[str]:
    """The comment lines at the top of a YAML file (kept when it is rewritten)."""
    out = []
    for line in file.read_text(encoding="utf-8").splitlines():
        if not line.startswith("#"):
            break
        out.append(line)
    return out
