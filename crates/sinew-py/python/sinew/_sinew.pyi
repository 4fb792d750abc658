"""Type stubs of the Rust extension ``sinew._sinew`` (re-exported by ``sinew``)."""

from os import PathLike
from typing import Any, Optional, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

SKIN_METHODS: list[str]
__version__: str

ClipRef = Union[str, int, None]
FloatArray = npt.NDArray[np.float32]

class ClipInfo(TypedDict):
    name: str
    index: int
    start: float
    end: float
    duration: float
    events: list[tuple[str, float]]

class MeshInfo(TypedDict, total=False):
    name: str
    vertices: int
    indices: npt.NDArray[np.uint32]
    skinned: bool
    morph_targets: int
    has_normals: bool
    node: int
    mesh: int
    primitive: int

class Model:
    """A glTF character model (skeleton, clips, meshes), immutable and shareable; pickles."""

    @staticmethod
    def from_gltf(path: Union[str, PathLike[str]]) -> Model:
        """Loads a ``.gltf`` or ``.glb`` file (``FileNotFoundError``/``OSError`` when unreadable,
        ``ValueError`` with Sinew's message when invalid)."""
    @staticmethod
    def from_bytes(data: bytes, name: str = "model.glb", base: Optional[str] = None) -> Model:
        """Loads a model from file bytes; ``base`` is the folder of a ``.gltf``'s buffers."""
    @property
    def name(self) -> str: ...
    @property
    def path(self) -> Optional[str]: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def parents(self) -> list[int]:
        """Parent joint index per joint, -1 for roots."""
    @property
    def joint_count(self) -> int: ...
    @property
    def vertex_count(self) -> int: ...
    @property
    def clip_names(self) -> list[str]: ...
    @property
    def clips(self) -> list[ClipInfo]: ...
    @property
    def meshes(self) -> list[MeshInfo]: ...
    def __reduce__(self) -> Any: ...

class Event(TypedDict):
    clip: int
    clip_name: str
    name: str
    time: float
    fading_out: bool

class RootMotionDelta(TypedDict):
    translation: list[float]
    yaw: float

class Instance:
    """One character of a model on Sinew's evaluation path."""

    def __init__(
        self,
        model: Model,
        clip: ClipRef = None,
        time: float = 0.0,
        speed: float = 1.0,
        skin: Optional[str] = "lbs",
    ) -> None: ...
    def play(self, clip: Union[str, int]) -> None: ...
    def cross_fade(self, clip: Union[str, int], duration: float) -> None: ...
    def seek(self, time: float) -> None: ...
    def pause(self) -> None: ...
    def resume(self) -> None: ...
    @property
    def paused(self) -> bool: ...
    speed: float
    loop_mode: str
    def set_skin(self, skin: str) -> None: ...
    def set_root_motion(self, joint: Union[int, str, None]) -> None: ...
    @property
    def clip(self) -> Optional[str]: ...
    @property
    def clip_time(self) -> float: ...
    @property
    def time(self) -> float: ...
    @property
    def fading(self) -> Optional[tuple[str, float]]: ...
    def advance(self, dt: float) -> tuple[list[Event], RootMotionDelta]:
        """Advances the clocks, evaluates the pose and deforms the meshes."""
    def pose(self, out: Optional[FloatArray] = None) -> FloatArray:
        """Model-space joint matrices ``[J, 4, 4]`` (row-major)."""
    def morph_weights(self) -> list[float]: ...
    def positions(self, mesh: int = 0) -> FloatArray: ...
    def normals(self, mesh: int = 0) -> Optional[FloatArray]: ...

class Primitive(TypedDict):
    node: int
    mesh: int
    primitive: int
    start: int
    count: int

class BakeResult(TypedDict):
    model: str
    clip: Optional[str]
    skin: str
    times: FloatArray
    positions: FloatArray
    normals: Optional[FloatArray]
    joints: FloatArray
    primitives: list[Primitive]

def bake(
    model: Model,
    clip: ClipRef = None,
    times: Union[Sequence[float], npt.NDArray[np.floating[Any]], None] = None,
    *,
    fps: Optional[float] = None,
    skin: str = "lbs",
    out: Optional[dict[str, FloatArray]] = None,
) -> BakeResult:
    """Bakes a clip at ``times`` (or every ``1/fps`` s, or its key times): positions and normals
    ``[T, V, 3]``, joint matrices ``[T, J, 4, 4]``; the GIL is released."""

def simulate(
    model: Model,
    count: int = 1000,
    seconds: float = 5.0,
    hz: float = 60.0,
    skin: str = "lbs",
    threads: Optional[int] = None,
) -> dict[str, Any]:
    """A headless crowd; the dict ``sinew simulate --json`` prints (``state_hash`` etc.)."""

def warp_image(
    rgba: npt.NDArray[np.uint8],
    src_handles: Any,
    dst_handles: Any,
    method: str = "rigid",
    *,
    alpha: float = 1.0,
    grid: Optional[int] = None,
    out: Optional[npt.NDArray[np.uint8]] = None,
) -> npt.NDArray[np.uint8]:
    """MLS image warp moving ``src_handles`` to ``dst_handles`` (``[N, 2]`` pixels)."""

def bone_heat(
    positions: Any,
    triangles: Any,
    joint_positions: Any,
    parents: Sequence[int],
    *,
    visibility: bool = True,
    weld: bool = True,
    allow_open_mesh: bool = False,
) -> npt.NDArray[np.float64]:
    """Bone-heat skin weights ``[V, J]`` for a closed mesh and a skeleton."""
