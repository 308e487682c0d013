"""Mapping files of ``fesgait import``: which markers, joint centres or columns of a lab's file hold what.

A mapping is YAML with a ``format`` key (``c3d``, ``markers`` or ``opensim``) that decides the rest of its
schema; unknown keys are errors and every problem is reported at once with its field path.  The shipped defaults
are built in (:data:`BUILT_IN`) and copied, with a comment on every field, to ``configs/mappings/<name>.yaml``
(a test keeps the two equal); ``docs/import.md`` describes every field.

Where a field holds a list of alternatives, the first alternative present in the file is used and the import's
notes say which.  A C3D landmark alternative is itself a list of marker labels whose mean is the landmark (for
example the two femoral epicondyles for the knee centre).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from fesgait.config.validation import format_validation_errors
from fesgait.errors import InputError
from fesgait.io.yaml_load import load_yaml_mapping

Side = Literal["right", "left"]
#: A lab axis with its sign, or ``auto`` (found from the data).
AxisChoice = Literal["auto", "+X", "-X", "+Y", "-Y", "+Z", "-Z"]
Landmark = Annotated[list[Annotated[list[str], Field(min_length=1)]], Field(min_length=1)]
Columns = Annotated[list[str], Field(min_length=1)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --- C3D -------------------------------------------------------------------------------------------------------

class C3dTrunk(_Strict):
    """The segment above the hip: from ``bottom`` (pelvis centre) up to ``top`` (thorax)."""

    top: Landmark = Field(description="thorax point at shoulder level, e.g. the mean of C7 and CLAV")
    bottom: Landmark = Field(description="pelvis centre, e.g. the mean of the two hip joint centres; also the "
                                         "reference of the gait events")


class C3dLeg(_Strict):
    """Landmarks of one leg: joint centres first, marker midpoints as fall-backs."""

    hip: Landmark = Field(description="hip joint centre")
    knee: Landmark = Field(description="knee joint centre")
    ankle: Landmark = Field(description="ankle joint centre (end of the shank: the ankle is locked)")
    heel: Landmark = Field(description="heel marker: gait events and the footprint on the force plate")
    toe: Landmark = Field(description="forefoot marker: gait events and the footprint on the force plate")


class C3dAxes(_Strict):
    """Lab axes; ``auto`` finds them from the data (``docs/import.md``)."""

    vertical: AxisChoice = Field("auto", description="lab axis pointing up")
    forward: AxisChoice = Field("auto", description="lab axis of the walking direction")


class C3dPlates(_Strict):
    """Force-plate processing and the rule that decides whether a stance was fully on a plate."""

    contact_threshold_n: float = Field(20.0, gt=0, description="vertical force above which a plate is loaded [N]")
    margin_m: float = Field(0.0, ge=-0.1, le=0.1, description="how far the heel and toe markers may lie outside "
                                                              "the plate's outline at mid-stance [m]")
    event_tolerance_s: float = Field(0.08, gt=0, le=0.3, description="largest difference between the plate's "
                                     "contact and the stance found from the markers, at either end [s]")


class C3dMapping(_Strict):
    """Mapping of a C3D file (markers and joint centres, force platforms)."""

    format: Literal["c3d"]
    description: str = ""
    trunk: C3dTrunk
    right: C3dLeg | None = None
    left: C3dLeg | None = None
    axes: C3dAxes = C3dAxes()
    plates: C3dPlates = C3dPlates()


# --- marker tables ---------------------------------------------------------------------------------------------

class MarkerTableSide(_Strict):
    """Marker name prefixes (``<name>.PosX``/``.PosY`` [m]) and force-plate columns of one side."""

    shoulder: str
    hip: str
    knee: str
    ankle: str
    force_x: str = Field(description="ground-on-foot force along the walking direction [N]")
    force_y: str = Field(description="ground-on-foot vertical force [N]")
    moment_z: str = Field(description="plate moment about its origin at floor level [N m]")


class MarkerTableMapping(_Strict):
    """Mapping of a sagittal marker table with a force plate in columns (for example the CSU trial)."""

    format: Literal["markers"]
    description: str = ""
    time: str = Field("TimeStamp", description="time column [s]")
    forward: Literal["+X", "-X"] = Field("+X", description="table axis of the walking direction")
    loaded_threshold_n: float = Field(20.0, gt=0, description="vertical force above which the centre of "
                                                              "pressure is computed [N]")
    right: MarkerTableSide | None = None
    left: MarkerTableSide | None = None


# --- OpenSim ---------------------------------------------------------------------------------------------------

class OpenSimCoordinates(_Strict):
    """Model coordinates shared by both sides (column names, alternatives in order)."""

    pelvis_tilt: Columns = Field(description="pelvis rotation about the lab's Z axis (posterior tilt positive)")
    pelvis_tx: Columns = Field(description="pelvis origin along X [m]")
    pelvis_ty: Columns = Field(description="pelvis origin along Y [m]")
    lumbar_extension: Columns = Field(description="torso relative to the pelvis, extension positive")


class OpenSimSide(_Strict):
    """Coordinates and ground-reaction columns of one side."""

    hip_flexion: Columns = Field(description="thigh relative to the pelvis, flexion positive")
    knee_angle: Columns = Field(description="shank relative to the thigh; sign: knee_flexion_sign")
    grf_x: Columns = Field(description="ground-on-foot force along X [N]")
    grf_y: Columns = Field(description="ground-on-foot force along Y [N]")
    cop_x: Columns = Field(description="point of application along X [m]")


class OpenSimMapping(_Strict):
    """Mapping of OpenSim inverse-kinematics and ground-reaction storage files (.mot/.sto)."""

    format: Literal["opensim"]
    model: str = Field(description="model family the column names and signs belong to")
    description: str = ""
    knee_flexion_sign: Literal[-1, 1] = Field(description="+1 when the model's knee angle is positive in "
                                                          "flexion, -1 when negative")
    hip_in_pelvis_m: tuple[float, float] = Field(description="hip joint centre in the pelvis frame, x forward "
                                                             "and y up, unscaled model [m]")
    trunk_segment: Literal["pelvis", "torso"] = Field(
        "torso", description="segment above the hip written as the trunk: torso (pelvis tilt + lumbar extension, "
                             "the default) or pelvis")
    contact_threshold_n: float = Field(20.0, gt=0, description="vertical force above which the point of "
                                                               "application is used [N]")
    coordinates: OpenSimCoordinates
    right: OpenSimSide | None = None
    left: OpenSimSide | None = None


Mapping = Annotated[C3dMapping | MarkerTableMapping | OpenSimMapping, Field(discriminator="format")]
_ADAPTER: TypeAdapter[Mapping] = TypeAdapter(Mapping)


def parse_mapping(data: object, source: str) -> Mapping:
    """Validate a mapping given as plain data; every problem in one :class:`InputError`."""
    try:
        return _ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise InputError(source, format_validation_errors(exc)) from None


def load_mapping(path: str | Path) -> Mapping:
    """Read and validate a mapping file (YAML)."""
    return parse_mapping(load_yaml_mapping(path), str(path))


# --- built-in defaults (copied to configs/mappings/*.yaml) -----------------------------------------------------

def _c3d_leg(s: str) -> C3dLeg:
    return C3dLeg(hip=[[f"{s}HJC"], [f"{s}GTR"]],
                  knee=[[f"{s}KJC"], [f"{s}LFC", f"{s}MFC"], [f"{s}KNE"]],
                  ankle=[[f"{s}AJC"], [f"{s}LMAL", f"{s}MMAL"], [f"{s}ANK"]],
                  heel=[[f"{s}CAL"], [f"{s}HEE"]],
                  toe=[[f"{s}MT2"], [f"{s}TOE"], [f"{s}MT1", f"{s}MT5"]])


def _opensim_side(s: str, knee_angle: list[str]) -> OpenSimSide:
    def grf(c: str) -> list[str]:
        return [f"ground_force_{s}_{c}", f"{s}_ground_force_{c}", f"{s.upper()}_ground_force_{c}"]
    return OpenSimSide(hip_flexion=[f"hip_flexion_{s}"], knee_angle=knee_angle, grf_x=grf("vx"), grf_y=grf("vy"),
                       cop_x=grf("px"))


_OPENSIM_COORDINATES = OpenSimCoordinates(pelvis_tilt=["pelvis_tilt"], pelvis_tx=["pelvis_tx"],
                                          pelvis_ty=["pelvis_ty"], lumbar_extension=["lumbar_extension", "lumbar"])

#: Shipped mappings by name; ``configs/mappings/<name>.yaml`` holds the same values with comments.
BUILT_IN: dict[str, Mapping] = {
    "c3d-default": C3dMapping(
        format="c3d",
        description="joint centres RHJC/RKJC/RAJC (LHJC/...) as exported by Vicon Nexus, Plug-in Gait style "
                    "marker names as fall-backs",
        trunk=C3dTrunk(top=[["C7", "CLAV"]], bottom=[["RHJC", "LHJC"], ["RASI", "LASI", "RPSI", "LPSI"]]),
        right=_c3d_leg("R"), left=_c3d_leg("L")),
    "csu-markers": MarkerTableMapping(
        format="markers",
        description="CSU Human Motion and Control Lab 2-D treadmill tables (GaitAnalysisToolKit), right side",
        right=MarkerTableSide(shoulder="RSHO", hip="RGTRO", knee="RLEK", ankle="RLM", force_x="FP2.ForX",
                              force_y="FP2.ForY", moment_z="FP2.MomZ")),
    "opensim-gait2392": OpenSimMapping(
        format="opensim", model="gait2392",
        description="gait2392, gait2354, gait10dof18musc and the Moco 2-D walker: knee angle negative in flexion",
        knee_flexion_sign=-1, hip_in_pelvis_m=(-0.0707, -0.0661), coordinates=_OPENSIM_COORDINATES,
        right=_opensim_side("r", ["knee_angle_r"]), left=_opensim_side("l", ["knee_angle_l"])),
    "opensim-rajagopal": OpenSimMapping(
        format="opensim", model="rajagopal",
        description="Rajagopal 2015/2016 full-body model (walker_knee joints): knee angle positive in flexion",
        knee_flexion_sign=1, hip_in_pelvis_m=(-0.0563, -0.0785), coordinates=_OPENSIM_COORDINATES,
        right=_opensim_side("r", ["knee_angle_r"]), left=_opensim_side("l", ["knee_angle_l"])),
}

#: The built-in mapping used for each format when none is given (OpenSim: see :func:`default_opensim_mapping`).
DEFAULT_FOR_FORMAT = {"c3d": "c3d-default", "markers": "csu-markers", "opensim": "opensim-gait2392"}


def default_opensim_mapping(column_paths: list[str]) -> str:
    """Name of the built-in OpenSim mapping that fits a kinematics file's columns.

    Rajagopal-style files are recognised by their knee joint (``walker_knee_r`` in full column paths) or the
    patella coordinate ``knee_angle_r_beta``; anything else gets the gait2392 mapping.  The importer then checks
    that the knee flexes positive with the chosen sign and says which mapping to use when it does not.
    """
    if any("walker_knee" in c or "knee_angle_r_beta" in c or "knee_angle_l_beta" in c for c in column_paths):
        return "opensim-rajagopal"
    return "opensim-gait2392"
