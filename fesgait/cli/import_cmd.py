"""``fesgait import``: a lab's recording (C3D, OpenSim, marker table) to the trajectory CSV of ``simulate``."""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from fesgait.cli.common import console, err_console, handle_errors
from fesgait.errors import InputError

if TYPE_CHECKING:  # imported where used: slow to import, not needed at start-up
    from fesgait.config.mapping import (
    C3dMapping,
    MarkerTableMapping,
    OpenSimMapping,
    Side,
)
    from fesgait.importing.result import ImportResult

EXTENSIONS = {".c3d": "c3d", ".mot": "opensim", ".sto": "opensim", ".xml": "opensim", ".txt": "markers",
              ".tsv": "markers", ".dat": "markers"}


class SideChoice(StrEnum):
    right = "right"
    left = "left"


SIDES: dict[SideChoice, Side] = {SideChoice.right: "right", SideChoice.left: "left"}


class FormatChoice(StrEnum):
    auto = "auto"
    c3d = "c3d"
    opensim = "opensim"
    markers = "markers"


class TrunkChoice(StrEnum):
    torso = "torso"
    pelvis = "pelvis"


def detect_format(path: Path) -> str:
    """Format from the extension, else from the first bytes (C3D header byte, OpenSim ``endheader``)."""
    if path.suffix.lower() in EXTENSIONS:
        return EXTENSIONS[path.suffix.lower()]
    try:
        head = path.read_bytes()[:4096]
    except OSError as exc:
        raise InputError(str(path), [f"cannot be read: {exc}"]) from None
    if len(head) > 1 and head[1] == 0x50:
        return "c3d"
    if b"endheader" in head.lower():
        return "opensim"
    raise InputError(str(path), ["cannot tell the format from the name or the content; give --format"])


def _mapping(fmt: str, mapping_file: Path | None, source: Path
             ) -> tuple[C3dMapping | MarkerTableMapping | OpenSimMapping, str, str]:
    """The mapping, its text for the header and its name (the shipped one's, or the file's stem)."""
    from fesgait.config.mapping import BUILT_IN, DEFAULT_FOR_FORMAT, default_opensim_mapping, load_mapping
    from fesgait.io.hashing import file_sha256
    from fesgait.io.opensim import read_storage

    if mapping_file is not None:
        mapping = load_mapping(mapping_file)
        if mapping.format != fmt:
            raise InputError(str(mapping_file), [f"a mapping for format {mapping.format!r}, the source is {fmt!r}"])
        return mapping, f"{mapping_file} sha256 {file_sha256(mapping_file)}", mapping_file.stem
    name = DEFAULT_FOR_FORMAT[fmt]
    if fmt == "opensim":
        name = default_opensim_mapping(read_storage(source).columns)
    return BUILT_IN[name], f"built-in {name} (= configs/mappings/{name}.yaml)", name


def opensim_files(sources: list[Path]) -> tuple[Path, Path, Path | None]:
    """Kinematics, ground reaction and ExternalLoads file of an OpenSim trial: ``ik.mot grf.mot``, ``ik.mot
    grf.xml`` (the ground reaction is the XML's datafile) or ``ik.mot grf.mot grf.xml``."""
    from fesgait.io.external_loads import read_external_loads

    xml = [p for p in sources if p.suffix.lower() == ".xml"]
    data = [p for p in sources if p.suffix.lower() != ".xml"]
    if len(xml) > 1 or not 1 <= len(data) <= 2 or (len(data) == 1 and not xml) or sources[0] not in data:
        raise InputError("options", ["OpenSim takes the kinematics .mot/.sto, then the ground reaction .mot/.sto "
                                     "and/or the trial's ExternalLoads .xml (which names the ground-reaction file)"])
    if xml and sources[-1] != xml[0]:
        raise InputError("options", ["give the ExternalLoads .xml last: kinematics, ground reaction, xml"])
    loads_path = xml[0] if xml else None
    if len(data) == 2:
        return data[0], data[1], loads_path
    assert loads_path is not None
    loads = read_external_loads(loads_path)
    if loads.datafile is None:
        raise InputError(str(loads_path), ["names no datafile; give the ground-reaction file before the .xml"])
    if not loads.datafile.is_file():
        raise InputError(str(loads_path), [f"its datafile {loads.datafile} (relative to the .xml) is not found; "
                                           "give the ground-reaction file before the .xml"])
    return data[0], loads.datafile, loads_path


def trial_groups(kind: str, sources: list[Path]) -> list[list[Path]]:
    """The sources of each trial: one file each for C3D and marker tables; for OpenSim the kinematics, then the
    ground reaction and/or the ExternalLoads .xml, trial after trial."""
    if kind != "opensim":
        return [[p] for p in sources]
    groups: list[list[Path]] = []
    for p in sources:
        xml = p.suffix.lower() == ".xml"
        current = groups[-1] if groups else None
        starts_trial = current is None or (not xml and len(current) >= 2) or (xml and current[-1].suffix.lower()
                                                                              == ".xml")
        if starts_trial:
            if xml:
                raise InputError(str(p), ["an ExternalLoads .xml must follow a trial's kinematics (and ground "
                                          "reaction)"])
            groups.append([p])
        else:
            assert current is not None
            current.append(p)
    for g in groups:
        if len(g) < 2:
            raise InputError(str(g[0]), ["OpenSim needs two files per trial: the kinematics and then the ground "
                                         "reaction (or the trial's ExternalLoads .xml)"])
    return groups


def _import_trial(kind: str, files: list[Path], side: Side, mapping_file: Path | None,
                  trunk_segment: TrunkChoice | None, step_s: float | None
                  ) -> tuple[ImportResult, list[Path], str, list[str]]:
    """One trial: the import, the files it read, the mapping's text and the header's extra lines."""
    from fesgait.config.mapping import C3dMapping, MarkerTableMapping, OpenSimMapping
    from fesgait.importing.c3d_trial import import_c3d
    from fesgait.importing.opensim_sides import resolve_columns
    from fesgait.importing.resampling import resample_recording
    from fesgait.importing.result import ImportResult
    from fesgait.io.external_loads import read_external_loads
    from fesgait.io.marker_table import import_marker_table
    from fesgait.io.opensim import import_opensim, read_storage

    source = files[0]
    mapping, mapping_text, mapping_name = _mapping(kind, mapping_file, source)
    extra: list[str] = []
    if isinstance(mapping, OpenSimMapping):
        kin_path, grf_path, loads_path = opensim_files(files)
        used = [kin_path, grf_path] + ([loads_path] if loads_path else [])
        if trunk_segment is not None:
            mapping = mapping.model_copy(update={"trunk_segment": trunk_segment.value})
        extra.append(f"trunk segment: {mapping.trunk_segment}")
        loads = read_external_loads(loads_path) if loads_path else None
        mapping, side_notes = resolve_columns(read_storage(kin_path), read_storage(grf_path), side, mapping,
                                              mapping_name, mapping_file is not None, loads)
        result = import_opensim(kin_path, grf_path, side, mapping, step_s)
        if loads is not None and loads.datafile is not None and loads.datafile.resolve() != grf_path.resolve():
            side_notes.append(f"ground reaction read from {grf_path} as given, not from the datafile "
                              f"{loads.datafile} that {loads_path} names")
        result.notes[:0] = side_notes
        return result, used, mapping_text, extra
    if isinstance(mapping, C3dMapping):
        return import_c3d(str(source), side, mapping, 0.01 if step_s is None else step_s), files, mapping_text, extra
    if isinstance(mapping, MarkerTableMapping):
        result = import_marker_table(source, side, mapping)
        if step_s is not None:
            rec, note = resample_recording(result.recording, step_s)
            result = ImportResult(rec, result.format, result.side, result.axes, [*result.notes, note])
        return result, files, mapping_text, extra
    raise InputError(str(source), [f"no importer for {kind}"])  # pragma: no cover - format checked by _mapping


@handle_errors
def import_trajectory(
    sources: list[Path] = typer.Argument(..., help="Recording: C3D, marker table, or OpenSim kinematics (.mot/.sto) "
                                                   "then ground reaction (.mot/.sto) and/or ExternalLoads .xml; "
                                                   "several trials one after another."),
    side: SideChoice = typer.Option(..., "--side", help="Leg to import."),
    fmt: FormatChoice = typer.Option(FormatChoice.auto, "--format", help="Input format (auto: from the file)."),
    mapping_file: Path | None = typer.Option(None, "--mapping", help="Mapping YAML (default: a shipped one)."),
    trunk_segment: TrunkChoice | None = typer.Option(
        None, "--trunk-segment", help="OpenSim: segment above the hip written as the trunk (default torso)."),
    step_s: float | None = typer.Option(None, "--step-s", min=0.001, max=0.05,
                                        help="Output sample interval in seconds (C3D default 0.01, the solver "
                                             "step; OpenSim and marker tables default: the file's own times)."),
    output: Path = typer.Option(..., "-o", "--output", help="Trajectory CSV to write."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing output file."),
) -> None:
    """Write the trajectory CSV of one leg of the recording in SOURCES, ready for fesgait simulate.

    Several trials (C3D or marker files, or OpenSim kinematics + ground reaction per trial) are written one after
    another with a trial column; simulate keeps every stride within its trial.
    """
    from fesgait.importing.checks import plausibility_problems
    from fesgait.importing.provenance import header_lines
    from fesgait.importing.trials import join_trials
    from fesgait.io.atomic import check_outputs
    from fesgait.io.trajectory_csv import write_trajectory_csv

    check_outputs({"-o": output}, {**{f"SOURCE {i + 1}": p for i, p in enumerate(sources)}, "--mapping": mapping_file},
                  force)
    for path in sources:
        if not path.is_file():
            raise InputError(str(path), ["file not found"])
    kind = detect_format(sources[0]) if fmt == FormatChoice.auto else fmt.value
    if kind == "opensim" and len(sources) < 2:
        raise InputError("options", ["OpenSim needs two files: the kinematics and then the ground reaction (or the "
                                     "trial's ExternalLoads .xml)"])
    if trunk_segment is not None and kind != "opensim":
        raise InputError("options", ["--trunk-segment applies to OpenSim files only"])
    if fmt == FormatChoice.auto:
        other = [p for p in sources[1:] if detect_format(p) != kind]
        if other:
            raise InputError(str(other[0]), [f"is not {kind} like {sources[0]}: import trials of one format "
                                             "together"])
    groups = trial_groups(kind, sources)
    trials = [_import_trial(kind, g, SIDES[side], mapping_file, trunk_segment, step_s) for g in groups]
    problems = [f"{g[0]}: {p}" for (r, *_), g in zip(trials, groups, strict=True)
                for p in plausibility_problems(r.recording)]
    if problems:
        raise InputError("", [*problems, "nothing written"])
    result, files, mapping_text, extra = trials[0]
    if len(trials) > 1:
        from fesgait.importing.result import ImportResult

        recording, trial_notes = join_trials([t[0] for t in trials], [str(g[0]) for g in groups])
        notes = [*trial_notes, *(f"trial {k}: {n}" for k, t in enumerate(trials, start=1) for n in t[0].notes)]
        axes = "; ".join(f"trial {k}: {t[0].axes}" for k, t in enumerate(trials, start=1))
        result = ImportResult(recording, result.format, result.side, axes, notes,
                              [src for t in trials for src in t[0].event_sources])
        files = [f for t in trials for f in t[1]]
        texts = sorted({t[2] for t in trials})
        mapping_text = texts[0] if len(texts) == 1 else "; ".join(texts)
    for note in result.notes:
        err_console.print(f"note: {note}", soft_wrap=True, markup=False)
    write_trajectory_csv(output, result.recording, header_lines(result, files, mapping_text, extra))
    rec = result.recording
    strikes = "" if rec.heel_strike is None else f", {int(rec.heel_strike.sum())} heel strikes"
    if result.event_sources:
        from fesgait.importing.gait_events import count_sources
        strikes += f" ({count_sources(result.event_sources)})"
    count = f", {len(trials)} trials" if len(trials) > 1 else ""
    console.print(f"wrote {output}: {rec.n_samples} samples, {rec.time_s[0]:.2f}-{rec.time_s[-1]:.2f} s"
                  f"{strikes}{count} ({result.side} leg, {result.format})")
