"""Import an OpenSim model: read it with OpenSim, then the texts of its folder (the plant's SDF,
the FES muscles, the segments, the report) under `hapc model import`'s names; the bundled
models/ data are the same texts of gait10dof18musc (tools/derive_reference_data.py)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from hapc_drake.config.model_folder import MUSCLES_FILE, REPORT_FILE, SDF_FILE, SEGMENTS_FILE
from hapc_drake.config.typed_yaml import ConfigError
from hapc_drake.model_import.muscle_file import muscles_text
from hapc_drake.model_import.osim_reader import OsimModel
from hapc_drake.model_import.report import report_text
from hapc_drake.model_import.sdf_writer import sdf_text
from hapc_drake.model_import.segments_file import segments_text


def model_texts(model: OsimModel) -> dict[str, str]:
    """Each file of `model`'s folder, by its name in a `hapc model import` folder."""
    return {SDF_FILE: sdf_text(model), MUSCLES_FILE: muscles_text(model),
            SEGMENTS_FILE: segments_text(model), REPORT_FILE: report_text(model)}


def checked_texts(model: OsimModel, source: Path | str) -> dict[str, str]:
    """`model_texts(model)`, each checked as a subject's `model:` folder's files are when
    loaded (hapc_drake.config.model_files), before anything is written: an import never
    writes a folder that loading would refuse. A problem names `source` and the file."""
    from hapc_drake.config.model_files import check_folder_files

    texts = model_texts(model)
    with tempfile.TemporaryDirectory(prefix="hapc-model-") as tmp:
        for name, text in texts.items():
            (Path(tmp) / name).write_text(text, encoding="utf-8")
        try:
            check_folder_files(Path(tmp))
        except ConfigError as err:
            raise ConfigError(source, f"{err.field} (of the {Path(err.file).name} it would "
                              "write)", err.problem) from None
    return texts


def write_model_folder(model: OsimModel, folder: Path,
                       texts: dict[str, str] | None = None) -> list[Path]:
    """Write every file of `model` (its `texts`, if made already) into `folder` (which
    exists); returns their paths."""
    paths = []
    for name, text in (model_texts(model) if texts is None else texts).items():
        (folder / name).write_text(text, encoding="utf-8")
        paths.append(folder / name)
    return paths
