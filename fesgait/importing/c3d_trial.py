"""From a C3D file to one leg's trajectory: landmarks, lab axes, sagittal angles, gait events, plate forces.

Steps (``docs/import.md``): resolve the mapping's landmarks (joint centres, else marker midpoints); find the
vertical and the walking direction; cut the record to the span where the leg's kinematics exist and bring it
onto an even grid of ``step_s``; project onto the sagittal plane and compute the trunk, hip and knee angles;
find both feet's gait events from the markers; decide which stances a force plate saw completely; take those
stances' events from the plate and move every other event by the offset between the plate and the markers measured
on the trial's plate stances, so that all events lie on one time line (the plate's); write the force on the plate
stances, zero in swing and missing elsewhere.  The hip position is the hip joint centre's; ``simulate``
derives the hip acceleration from it after filtering.
"""

from __future__ import annotations

import numpy as np

from fesgait.config.mapping import C3dLeg, C3dMapping, Side
from fesgait.errors import InputError
from fesgait.importing import axes as lab_axes
from fesgait.importing.foot_force import (
    Foot,
    StanceVerdict,
    assemble,
    judge_stance,
    on_plate_time_line,
    row_on_grid,
    stride_counts,
)
from fesgait.importing.force_plates import ForcePlate, centre_of_pressure, contacts, remove_zero_offset
from fesgait.importing.gait_events import Phase, calibrate, count_sources, foot_events, phases
from fesgait.importing.resampling import average_onto, even_grid
from fesgait.importing.result import ImportResult
from fesgait.importing.sagittal import SagittalFrame, joint_angles, segment_angle
from fesgait.io.c3d import C3dContent, load_c3d
from fesgait.io.recording import Recording
from fesgait.model.params import FloatArray


def _landmark(content: C3dContent, alternatives: list[list[str]], what: str) -> tuple[FloatArray, str]:
    """Mean of the first alternative whose labels are all in the file, and its description."""
    for labels in alternatives:
        if all(lab in content.points for lab in labels):
            return np.mean([content.points[lab] for lab in labels], axis=0), f"{what} = {'+'.join(labels)}"
    tried = " or ".join("+".join(a) for a in alternatives)
    raise InputError(content.source, [f"no {what} landmark: none of {tried} is in the file (labels: "
                                      f"{', '.join(sorted(content.points)[:60])}); give them in a mapping file"])


def _leg(content: C3dContent, leg: C3dLeg, side: str) -> tuple[dict[str, FloatArray], list[str]]:
    out, used = {}, []
    for name in ("hip", "knee", "ankle", "heel", "toe"):
        out[name], text = _landmark(content, getattr(leg, name), f"{side} {name}")
        used.append(text)
    return out, used


def _axes(content: C3dContent, mapping: C3dMapping, trunk: dict[str, FloatArray],
          legs: dict[str, dict[str, FloatArray]]) -> tuple[FloatArray, FloatArray, str]:
    if mapping.axes.vertical == "auto":
        ups = np.vstack([trunk["top"] - leg["ankle"] for leg in legs.values()])
        up, up_how = lab_axes.find_vertical(ups, content.source)
    else:
        up, up_how = lab_axes.axis_vector(mapping.axes.vertical), f"{mapping.axes.vertical} (from the mapping)"
    if mapping.axes.forward == "auto":
        heel = np.vstack([leg["heel"] for leg in legs.values()])
        toe = np.vstack([leg["toe"] for leg in legs.values()])
        fwd, fwd_how = lab_axes.find_forward(trunk["bottom"], heel, toe, up, content.source)
    else:
        fwd = lab_axes.horizontal(lab_axes.axis_vector(mapping.axes.forward), up)
        if np.linalg.norm(fwd) < 0.5:
            raise InputError(content.source, ["axes.forward lies along the vertical; give a horizontal axis"])
        fwd, fwd_how = fwd / np.linalg.norm(fwd), f"{mapping.axes.forward} (from the mapping)"
    return fwd, up, f"walking direction (X) {fwd_how}; vertical (Y) {up_how}"


def _gait(content: C3dContent, frame: SagittalFrame, leg: dict[str, FloatArray], pelvis: FloatArray
          ) -> tuple[list[float], list[Phase]]:
    fwd = [frame.project(leg[k])[0] for k in ("heel", "toe")]
    hs, to = foot_events(content.time_s, fwd[0], fwd[1], frame.project(pelvis)[0])
    return hs, phases(hs, to)


def _span(content: C3dContent, arrays: list[FloatArray]) -> tuple[float, float]:
    ok = np.flatnonzero(np.all([np.all(np.isfinite(a), axis=1) for a in arrays], axis=0))
    if ok.size < 2:
        raise InputError(content.source, ["no frame has the trunk, hip, knee and ankle landmarks of this leg"])
    return float(content.time_s[ok[0]]), float(content.time_s[ok[-1]])


def _plates_on_grid(plates: list[ForcePlate], grid: FloatArray, step_s: float, frame: SagittalFrame,
                    threshold_n: float) -> dict[int, tuple[FloatArray, FloatArray, FloatArray]]:
    """Per plate: sagittal force [N] and centre of pressure along X [m] on the grid (from grid means of F, M)."""
    out = {}
    for p in plates:
        f = average_onto(p.time_s, p.force_n, grid, step_s)
        m = average_onto(p.time_s, p.moment_nm, grid, step_s)
        fx, fy = frame.project_vector(f)
        out[p.number] = (fx, fy, centre_of_pressure(f, m, p.centre_m, frame.up, threshold_n) @ frame.forward)
    return out


def import_c3d(path: str, side: Side, mapping: C3dMapping, step_s: float = 0.01) -> ImportResult:
    """Import one leg of a C3D trial (module docstring), on an even grid of ``step_s`` [s]."""
    content = load_c3d(path)
    notes = list(content.notes)
    if getattr(mapping, side) is None:
        raise InputError(content.source, [f"the mapping has no {side} leg"])
    trunk = {}
    for name in ("top", "bottom"):
        trunk[name], text = _landmark(content, getattr(mapping.trunk, name), f"trunk {name}")
        notes.append(f"landmark: {text}")
    legs: dict[str, dict[str, FloatArray]] = {}
    for s in ("right", "left"):
        leg_map = getattr(mapping, s)
        if leg_map is None:
            continue
        try:
            legs[s], used = _leg(content, leg_map, s)
        except InputError:
            if s == side:
                raise
            notes.append(f"the {s} leg's landmarks are missing: its gait events are unknown, so a force plate "
                         "it might share with the imported leg cannot be ruled out")
            continue
        if s == side:
            notes += [f"landmark: {u}" for u in used]
    fwd, up, axes_text = _axes(content, mapping, trunk, legs)
    floor = float(np.mean([p.corners_m @ up for p in content.plates])) if content.plates else 0.0
    frame = SagittalFrame(fwd, up, floor)
    where = "the force plates' surface" if content.plates else "the lab origin (no force plate)"
    notes.append(f"floor at {floor:.3f} m along the vertical: {where}")

    threshold = mapping.plates.contact_threshold_n
    plates: list[ForcePlate] = []
    plate_contacts: dict[int, list[tuple[float, float]]] = {}
    for plate in content.plates:
        plate, note = remove_zero_offset(plate, up, threshold)
        plates.append(plate)
        plate_contacts[plate.number] = contacts(plate.time_s, plate.force_n @ up, threshold)
        notes.append(note)
    gait = {s: _gait(content, frame, leg, trunk["bottom"]) for s, leg in legs.items()}
    other = next((s for s in legs if s != side), None)
    me = legs[side]
    foot = Foot(content.time_s, me["heel"], me["toe"])
    other_foot = (Foot(content.time_s, legs[other]["heel"], legs[other]["toe"]) if other else
                  Foot(content.time_s[:0], np.zeros((0, 3)), np.zeros((0, 3))))
    hs, foot_phases = gait[side]
    other_phases = gait[other][1] if other else []
    verdicts: list[StanceVerdict] = [judge_stance(ph, foot, other_foot, other_phases, plates, plate_contacts, frame,
                                                  mapping.plates) for ph in foot_phases if ph.kind == "stance"]
    # The other foot's plate stances calibrate the markers too (one walker, one marker set).
    other_verdicts = [judge_stance(ph, other_foot, foot, foot_phases, plates, plate_contacts, frame, mapping.plates)
                      for ph in other_phases if ph.kind == "stance"] if other else []
    cal = calibrate([(s, v.stance, v.contact, v.plate) for s, vs in ((side, verdicts), (other, other_verdicts))
                     for v in vs if v.contact is not None and v.plate is not None and s is not None])
    notes.append(cal.describe())
    found = verdicts  # as the markers found the stances, for the notes
    strikes, foot_phases, verdicts = on_plate_time_line(hs, foot_phases, verdicts, cal)

    t0, t1 = _span(content, [trunk["top"], trunk["bottom"], me["hip"], me["knee"], me["ankle"]])
    grid = even_grid(t0, t1, step_s)

    def on_grid(p: FloatArray) -> tuple[FloatArray, FloatArray]:
        return frame.project(average_onto(content.time_s, p, grid, step_s))

    (tx, ty), (bx, by) = on_grid(trunk["top"]), on_grid(trunk["bottom"])
    (hx, hy), (kx, ky), (ax, ay) = on_grid(me["hip"]), on_grid(me["knee"]), on_grid(me["ankle"])
    trunk_rad = segment_angle(bx, by, tx, ty)
    hip_rad, knee_rad = joint_angles(trunk_rad, segment_angle(hx, hy, kx, ky), segment_angle(kx, ky, ax, ay))
    ok = np.flatnonzero(np.isfinite(trunk_rad + hip_rad + knee_rad))
    if ok.size < 3:
        raise InputError(content.source, [f"fewer than 3 samples of {step_s * 1000:g} ms have every landmark"])
    keep = slice(int(ok[0]), int(ok[-1]) + 1)
    grid, trunk_rad, hip_rad, knee_rad, hx, hy = (a[keep] for a in (grid, trunk_rad, hip_rad, knee_rad, hx, hy))
    notes.append(f"kept {grid[0]:.3f}-{grid[-1]:.3f} s, where the trunk and the {side} leg's landmarks are "
                 f"present; resampled from {1 / float(np.median(np.diff(content.time_s))):g} Hz to "
                 f"{step_s * 1000:g} ms (mean over each output interval)")
    plate_signals = _plates_on_grid(plates, grid, step_s, frame, threshold)
    force = assemble(grid, [t for t, _ in strikes], foot_phases, verdicts, plate_signals)
    rows = [(float(grid[k]), src) for t, src in strikes if (k := row_on_grid(grid, t)) is not None]
    if rows:
        notes.append(f"{side} heel strikes (row, source): " + "; ".join(f"{t:.3f} s {src}" for t, src in rows))

    for v in found:
        st = v.stance
        if v.plate is not None:
            notes.append(f"{side} stance {st.start_s:.2f}-{st.stop_s:.2f} s: on force plate {v.plate}")
        else:
            notes.append(f"{side} stance {st.start_s:.2f}-{st.stop_s:.2f} s: {v.reason}; its force is written as "
                         "missing (unknown, not zero), so simulate leaves the stride out")
    if foot_phases:
        notes.append(f"{side} foot's phase known {foot_phases[0].start_s:.2f}-{foot_phases[-1].stop_s:.2f} s "
                     "(first to last gait event found): its force is missing before and after")
    n_strides, n_complete = stride_counts(force.heel_strike, np.isfinite(force.grf_y_n))
    notes.append(f"heel strikes from the plate where it saw the stance, else from the markers (Zeni et al. 2008): "
                 f"{int(force.heel_strike.sum())} ({count_sources([src for _, src in rows]) or 'none'}); strides: "
                 f"{n_strides}, {n_complete} with a complete force record, {n_strides - n_complete} flagged")
    rec = Recording(source=content.source, time_s=grid, trunk_rad=trunk_rad, hip_rad=hip_rad, knee_rad=knee_rad,
                    grf_x_n=force.grf_x_n, grf_y_n=force.grf_y_n, hip_x_m=hx, hip_y_m=hy,
                    cop_x_m=force.cop_x_m, heel_strike=force.heel_strike)
    return ImportResult(rec, "c3d", side, axes_text, notes, [src for _, src in rows])
