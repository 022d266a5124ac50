"""
supsafe C++ core: vehicle model, grid, viability kernel, pure pursuit, supervisor, simulator
"""
from __future__ import annotations
import collections.abc
import enum
import numpy
import numpy.typing
import typing
__all__: list[str] = ['ActuatorInput', 'CarStatus', 'Centerline', 'CollisionRule', 'Decision', 'Fallback', 'FootprintCollision', 'Integrator', 'KINEMATIC_SPEED', 'KernelParams', 'KernelProfile', 'Lidar', 'LidarParams', 'MAX_STEER_DELAY', 'OccupancyGrid', 'PurePursuit', 'PurePursuitParams', 'Simulator', 'SimulatorConfig', 'Supervisor', 'SupervisorParams', 'SupervisorStatus', 'TtcCollision', 'Vehicle', 'VehicleParams', 'ViabilityKernel', 'actuator_input', 'constrain_accel', 'constrain_steer_rate', 'dynamics', 'integrate', 'squared_distance_transform', 'time_supervisor']
class Integrator(enum.Enum):
    """
    Integration scheme of one physics step.
    """
    Euler: typing.ClassVar[Integrator]
    RK4: typing.ClassVar[Integrator]
    @classmethod
    def __new__(cls, value):
        ...
class VehicleParams:
    """
    Vehicle parameters (SI units); defaults are f1tenth_gym's.
    """
    __hash__: typing.ClassVar[None] = None
    @staticmethod
    def field_names() -> list:
        """
        Names of all fields, in declaration order.
        """
    def __copy__(self) -> VehicleParams:
        ...
    def __deepcopy__(self, arg0: dict) -> VehicleParams:
        ...
    def __eq__(self, arg0: VehicleParams) -> bool:
        ...
    def __getstate__(self) -> dict:
        ...
    def __init__(self, **kwargs) -> None:
        """
        VehicleParams(**fields): every field defaults to f1tenth_gym's value. Not validated here; call validate() (Vehicle does).
        """
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: dict) -> None:
        ...
    def to_dict(self) -> dict:
        """
        All fields as a {name: float} dict.
        """
    def validate(self) -> None:
        """
        Raise ValueError naming the first parameter that is not finite or out of range.
        """
    @property
    def C_Sf(self) -> float:
        ...
    @C_Sf.setter
    def C_Sf(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def C_Sr(self) -> float:
        ...
    @C_Sr.setter
    def C_Sr(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def I(self) -> float:
        ...
    @I.setter
    def I(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def a_max(self) -> float:
        ...
    @a_max.setter
    def a_max(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def h(self) -> float:
        ...
    @h.setter
    def h(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def length(self) -> float:
        ...
    @length.setter
    def length(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def lf(self) -> float:
        ...
    @lf.setter
    def lf(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def lr(self) -> float:
        ...
    @lr.setter
    def lr(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def m(self) -> float:
        ...
    @m.setter
    def m(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def mu(self) -> float:
        ...
    @mu.setter
    def mu(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def s_max(self) -> float:
        ...
    @s_max.setter
    def s_max(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def s_min(self) -> float:
        ...
    @s_min.setter
    def s_min(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def sv_max(self) -> float:
        ...
    @sv_max.setter
    def sv_max(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def sv_min(self) -> float:
        ...
    @sv_min.setter
    def sv_min(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def v_max(self) -> float:
        ...
    @v_max.setter
    def v_max(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def v_min(self) -> float:
        ...
    @v_min.setter
    def v_min(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def v_switch(self) -> float:
        ...
    @v_switch.setter
    def v_switch(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def width(self) -> float:
        ...
    @width.setter
    def width(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class ActuatorInput:
    """
    Actuator inputs: steering rate [rad/s], acceleration [m/s^2].
    """
    def __init__(self, steer_rate: typing.SupportsFloat | typing.SupportsIndex, accel: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    def __iter__(self) -> collections.abc.Iterator:
        ...
    def __repr__(self) -> str:
        ...
    @property
    def accel(self) -> float:
        ...
    @accel.setter
    def accel(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def steer_rate(self) -> float:
        ...
    @steer_rate.setter
    def steer_rate(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Vehicle:
    """
    A car: 7-state single-track model plus the steering-command FIFO delay.
    
    Non-finite commands never raise: NaN (or +-inf) commands make the state NaN (a steering command after it leaves the FIFO).
    """
    def __copy__(self) -> Vehicle:
        ...
    def __deepcopy__(self, arg0: dict) -> Vehicle:
        ...
    def __init__(self, params: VehicleParams = ..., integrator: Integrator = ..., dt: typing.SupportsFloat | typing.SupportsIndex = 0.01, steer_delay_steps: typing.SupportsInt | typing.SupportsIndex = 2) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def copy(self) -> Vehicle:
        """
        An independent copy (state and FIFO).
        """
    def reset(self, state: typing.Any, pending_steer: typing.Any = 0.0) -> None:
        """
        Set the state (7,) and the steering FIFO: a float fills it (f1tenth_gym: zeros), an array of shape (steer_delay_steps,) sets it, oldest (next applied) first.
        """
    def rollout(self, actions: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
        """
        Step once per row of actions (N, 2) [steer, speed]; returns the (N, 7) states after each step. Runs without the GIL.
        """
    def step(self, steer: typing.SupportsFloat | typing.SupportsIndex, speed: typing.SupportsFloat | typing.SupportsIndex) -> None:
        """
        One physics step of dt under a (steering [rad], speed [m/s]) command.
        """
    @property
    def dt(self) -> float:
        ...
    @property
    def integrator(self) -> Integrator:
        ...
    @property
    def params(self) -> VehicleParams:
        """
        Copy of the parameters (they are fixed at construction, where they were validated).
        """
    @property
    def pending_steer(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Steering commands still in the FIFO, oldest (next applied) first.
        """
    @property
    def state(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        Copy of the state (7,) [x, y, steer, speed, yaw, yaw_rate, slip].
        """
    @property
    def steer_delay_steps(self) -> int:
        ...
class OccupancyGrid:
    """
    Occupancy grid of a track with its world frame and Euclidean distance field.
    
    ``free`` is a (ny, nx) bool/uint8 array, non-zero where drivable; row j is the map's y index with
    j = 0 at the origin (the bottom image row). ``resolution`` is metres per cell; ``origin`` is the
    world pose (x, y, yaw) of cell (0, 0)'s lower-left corner, as in a map_server yaml.
    """
    def __getstate__(self) -> tuple[typing.Any, float, tuple]:
        ...
    def __init__(self, free: numpy.ndarray, resolution: typing.SupportsFloat | typing.SupportsIndex, origin: typing.Any = (0.0, 0.0, 0.0)) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: tuple) -> None:
        ...
    def cell_center(self, i: typing.SupportsInt | typing.SupportsIndex, j: typing.SupportsInt | typing.SupportsIndex) -> tuple[float, float]:
        """
        world (x, y) of the centre of cell (i, j)
        """
    def distance(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        distance-field value [m] of the cell holding (x, y); 0 off the grid
        """
    def in_bounds(self, i: typing.SupportsInt | typing.SupportsIndex, j: typing.SupportsInt | typing.SupportsIndex) -> bool:
        ...
    def is_free(self, i: typing.SupportsInt | typing.SupportsIndex, j: typing.SupportsInt | typing.SupportsIndex) -> bool:
        """
        False outside the grid
        """
    def map_to_world(self, mx: typing.SupportsFloat | typing.SupportsIndex, my: typing.SupportsFloat | typing.SupportsIndex) -> tuple[float, float]:
        ...
    def world_to_cell(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex) -> tuple[int, int] | None:
        """
        (i, j) of the cell holding world point (x, y), or None off the grid
        """
    def world_to_map(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex) -> tuple[float, float]:
        ...
    @property
    def distance_field(self) -> numpy.ndarray:
        """
        read-only float32 (ny, nx) view: metres from each cell centre to the nearest occupied one
        """
    @property
    def free_cells(self) -> numpy.ndarray:
        """
        read-only uint8 (ny, nx) view: 1 where drivable
        """
    @property
    def hash(self) -> int:
        """
        64-bit FNV-1a hash of sizes, resolution, origin and occupancy
        """
    @property
    def nx(self) -> int:
        """
        number of cells along the map x axis (columns)
        """
    @property
    def ny(self) -> int:
        """
        number of cells along the map y axis (rows)
        """
    @property
    def origin(self) -> tuple:
        """
        (x, y, yaw) of cell (0, 0)'s lower-left corner
        """
    @property
    def resolution(self) -> float:
        """
        metres per cell
        """
    @property
    def shape(self) -> tuple[int, int]:
        """
        (ny, nx), the shape of the array views
        """
class Centerline:
    """
    Closed centerline through ``points`` (N, 2) in driving order; the last point joins the first.
    ``half_widths`` (N, 2) holds optional (right, left) half-widths [m]. Lateral offsets are positive to
    the left of the driving direction.
    """
    def __init__(self, points: typing.Any, half_widths: typing.Any = None) -> None:
        ...
    def __len__(self) -> int:
        ...
    def __repr__(self) -> str:
        ...
    def forward_distance(self, s0: typing.SupportsFloat | typing.SupportsIndex, s1: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        forward arc length from s0 to s1, in [0, length)
        """
    def heading_at(self, s: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        driving direction at arc length s [rad]
        """
    def point_at(self, s: typing.SupportsFloat | typing.SupportsIndex) -> tuple[float, float]:
        """
        (x, y) at arc length s (wrapped into [0, length))
        """
    def project(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex) -> tuple:
        """
        (s, lateral, segment) of the nearest point over all segments
        """
    def project_local(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, hint_segment: typing.SupportsInt | typing.SupportsIndex, window: typing.SupportsInt | typing.SupportsIndex) -> tuple:
        """
        (s, lateral, segment), searching only `window` segments either side of `hint_segment`
        """
    def project_many(self, points: typing.Any) -> tuple[numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.float64], numpy.typing.NDArray[numpy.int32]]:
        """
        project each row of an (M, 2) array: arrays (s, lateral, segment)
        """
    @property
    def arc_lengths(self) -> numpy.ndarray:
        """
        read-only (N,) view: arc length at each point, 0 at point 0
        """
    @property
    def half_widths(self) -> numpy.ndarray:
        """
        read-only (N, 2) view of the (right, left) half-widths; (0, 2) when none were given
        """
    @property
    def length(self) -> float:
        """
        closed length [m]
        """
    @property
    def points(self) -> numpy.ndarray:
        """
        read-only (N, 2) view of the points
        """
    @property
    def size(self) -> int:
        """
        number of points (= segments)
        """
class KernelProfile(enum.Enum):
    """
    Which transition model a kernel uses.
    """
    Paper: typing.ClassVar[KernelProfile]
    Robust: typing.ClassVar[KernelProfile]
    @classmethod
    def __new__(cls, value):
        ...
class KernelParams:
    """
    Viability kernel parameters (SI units). KernelParams(**fields) starts from the robust profile, or
    from the paper profile when profile='paper' is given; other keywords override single fields.
    Not validated here: call validate() (build does).
    """
    __hash__: typing.ClassVar[None] = None
    vehicle: VehicleParams
    @staticmethod
    def paper() -> KernelParams:
        """
        The authors' kernel (cell centre, kinematic, 0.4 s, 0.2 m shrink).
        """
    @staticmethod
    def robust() -> KernelParams:
        """
        The sound kernel (the default).
        """
    def __eq__(self, arg0: KernelParams) -> bool:
        ...
    def __getstate__(self) -> dict:
        ...
    def __init__(self, **kwargs) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, arg0: dict) -> None:
        ...
    def first_difference(self, other: KernelParams) -> str:
        ...
    def heading_bin(self, heading: typing.SupportsFloat | typing.SupportsIndex) -> int:
        ...
    def max_steer_at(self, speed: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        largest steering within the friction limit at this speed [rad]
        """
    def mode_speed(self, m: typing.SupportsInt | typing.SupportsIndex, speed_bin: typing.SupportsInt | typing.SupportsIndex = 0) -> float:
        """
        speed command of mode m from speed bin b [m/s] (constant speed: the kernel's)
        """
    def mode_steer(self, m: typing.SupportsInt | typing.SupportsIndex) -> float:
        ...
    def speed_bin(self, speed: typing.SupportsFloat | typing.SupportsIndex) -> int:
        ...
    def speed_bin_bounds(self, b: typing.SupportsInt | typing.SupportsIndex) -> tuple[float, float]:
        ...
    def speed_level(self, k: typing.SupportsInt | typing.SupportsIndex) -> float:
        ...
    def steer_bin(self, steer: typing.SupportsFloat | typing.SupportsIndex) -> int:
        ...
    def steer_level(self, a: typing.SupportsInt | typing.SupportsIndex) -> float:
        ...
    def to_dict(self) -> dict:
        """
        All fields as a dict (vehicle as a nested dict).
        """
    def validate(self) -> None:
        """
        Raise ValueError naming the first bad field.
        """
    @property
    def actuator_bins(self) -> int:
        ...
    @property
    def cell_size(self) -> float:
        ...
    @property
    def cells_per_metre(self) -> float:
        """
        x/y cells per metre [1/m]
        """
    @cells_per_metre.setter
    def cells_per_metre(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def check_heading_factor(self) -> int:
        """
        footprint checks use heading bins this many times finer (robust, odd)
        """
    @check_heading_factor.setter
    def check_heading_factor(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def dt(self) -> float:
        """
        physics step of the transition model [s]
        """
    @dt.setter
    def dt(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def footprint_disks(self) -> int:
        """
        disks covering the rectangle (robust)
        """
    @footprint_disks.setter
    def footprint_disks(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def heading_samples(self) -> int:
        """
        samples across a heading split (robust successors)
        """
    @heading_samples.setter
    def heading_samples(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def heading_splits(self) -> int:
        """
        sub-cells per heading bin (robust)
        """
    @heading_splits.setter
    def heading_splits(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def headings(self) -> int:
        """
        heading bins over 2*pi
        """
    @headings.setter
    def headings(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def integrator(self) -> Integrator:
        ...
    @integrator.setter
    def integrator(self, arg1: typing.Any) -> None:
        ...
    @property
    def intermediate_points(self) -> int:
        """
        footprint-checked instants inside a transition
        """
    @intermediate_points.setter
    def intermediate_points(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def live(self) -> int:
        """
        speed modes: 1 = a stopped state must be able to move off (live, default); 0 = a standstill is safe for ever
        """
    @live.setter
    def live(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def margin(self) -> float:
        """
        robust: clearance around the car's rectangle [m]; paper: track shrink distance [m]
        """
    @margin.setter
    def margin(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_steer(self) -> float:
        """
        steering of the outermost modes [rad]
        """
    @max_steer.setter
    def max_steer(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def mode_count(self) -> int:
        """
        number of modes (steering or (steering, speed))
        """
    @property
    def modes(self) -> int:
        """
        steering levels over [-max_steer, max_steer]
        """
    @modes.setter
    def modes(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def profile(self) -> KernelProfile:
        ...
    @profile.setter
    def profile(self, arg1: typing.Any) -> None:
        ...
    @property
    def speed(self) -> float:
        """
        constant speed (speeds == 1) or top speed level (speeds >= 2) [m/s]
        """
    @speed.setter
    def speed(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def speed_bins(self) -> int:
        ...
    @property
    def speed_samples(self) -> int:
        """
        samples across a speed bin (speed modes)
        """
    @speed_samples.setter
    def speed_samples(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def speeds(self) -> int:
        """
        speed levels: 1 = constant speed; >= 2 = (steering, speed) modes + stop
        """
    @speeds.setter
    def speeds(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def steer_bins(self) -> int:
        ...
    @property
    def steer_delay_steps(self) -> int:
        """
        actuator FIFO length (robust)
        """
    @steer_delay_steps.setter
    def steer_delay_steps(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def steer_samples(self) -> int:
        """
        samples across a steering split (robust successors)
        """
    @steer_samples.setter
    def steer_samples(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def steer_splits(self) -> int:
        """
        sub-cells per steering bin (robust)
        """
    @steer_splits.setter
    def steer_splits(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def steps_per_transition(self) -> int:
        ...
    @property
    def stop_speed(self) -> float:
        """
        speeds >= 2: top of the stopped speed bin [m/s]
        """
    @stop_speed.setter
    def stop_speed(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def transition_time(self) -> float:
        """
        how long a mode is held per transition [s]
        """
    @transition_time.setter
    def transition_time(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class ViabilityKernel:
    """
    Viability kernel of a track: build(grid, params), load(path, grid), lookups of world poses, numpy
    exports, save, audit. See kernel.hpp for the state space and the robust guarantee.
    """
    @staticmethod
    def build(grid: OccupancyGrid, params: KernelParams | None = None, threads: typing.SupportsInt | typing.SupportsIndex = 0, progress: typing.Any = None, table_cache: str = '') -> ViabilityKernel:
        """
        Build to the fixed point (GIL released). progress(iteration, removed) is called between sweeps. table_cache: a folder for speed kernels' successor tables ("": none; see kernel.hpp).
        """
    @staticmethod
    def load(path: str, grid: OccupancyGrid, params: KernelParams | None = None, table_cache: str = '') -> ViabilityKernel:
        """
        Load a kernel file; RuntimeError names a truncated/corrupt/other-version/other-map/other-params file.
        """
    @staticmethod
    def read(path: str, table_cache: str = '') -> ViabilityKernel:
        """
        Read a kernel file without checking its map (inspection/export only).
        """
    def __repr__(self) -> str:
        ...
    def audit(self, grid: OccupancyGrid, samples: typing.SupportsInt | typing.SupportsIndex = 100000, seed: typing.SupportsInt | typing.SupportsIndex = 0, threads: typing.SupportsInt | typing.SupportsIndex = 0, max_examples: typing.SupportsInt | typing.SupportsIndex = 10) -> dict:
        """
        Sample continuous states in the kernel and simulate every mode; dict with samples, violations, violation_rate, all_collide, seconds, examples.
        """
    def drivable(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex) -> bool:
        """
        K0 membership of a pose
        """
    def drivable_array(self, crop: bool = False) -> numpy.typing.NDArray[numpy.bool]:
        """
        K0 as a bool [nx, ny, headings] copy
        """
    def drivable_cell(self, i: typing.SupportsInt | typing.SupportsIndex, j: typing.SupportsInt | typing.SupportsIndex, h: typing.SupportsInt | typing.SupportsIndex) -> bool:
        ...
    def footprint_array(self, crop: bool = False) -> numpy.typing.NDArray[numpy.bool]:
        """
        The footprint-check set as a bool [nx, ny, check_headings] copy (robust: finer heading bins)
        """
    def heading_center(self, h: typing.SupportsInt | typing.SupportsIndex) -> float:
        """
        world-frame centre of heading bin h [rad]
        """
    def is_safe(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex, steer: typing.SupportsFloat | typing.SupportsIndex | None = None, speed: typing.SupportsFloat | typing.SupportsIndex | None = None) -> bool:
        """
        World pose (+ steering angle, + speed: default the top speed). Without steer: safe for every steering bin at the top speed bin.
        """
    def is_safe_cell(self, i: typing.SupportsInt | typing.SupportsIndex, j: typing.SupportsInt | typing.SupportsIndex, h: typing.SupportsInt | typing.SupportsIndex, s: typing.SupportsInt | typing.SupportsIndex | None = None) -> bool:
        ...
    def is_safe_many(self, poses: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> numpy.typing.NDArray[numpy.bool]:
        """
        Vectorised is_safe over an (N, 3), (N, 4) or (N, 5) array.
        """
    def locate(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex, steer: typing.SupportsFloat | typing.SupportsIndex = 0.0, speed: typing.SupportsFloat | typing.SupportsIndex | None = None) -> tuple | None:
        """
        (i, j, h, a) or None; a is the actuator bin (speed_bin * steer_bins + steer_bin)
        """
    def mode_speed(self, m: typing.SupportsInt | typing.SupportsIndex, speed_bin: typing.SupportsInt | typing.SupportsIndex = 0) -> float:
        ...
    def mode_steer(self, m: typing.SupportsInt | typing.SupportsIndex) -> float:
        ...
    def safe_array(self, steer_bin: typing.SupportsInt | typing.SupportsIndex | None = None, crop: bool = False, speed_bin: typing.SupportsInt | typing.SupportsIndex | None = None) -> numpy.typing.NDArray[numpy.bool]:
        """
        bool [nx, ny, headings] copy: one steering bin, or (None) safe for every steering bin, of one speed bin (None: the top one); crop to the bbox.
        """
    def safe_modes(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex, steer: typing.SupportsFloat | typing.SupportsIndex | None = None, speed: typing.SupportsFloat | typing.SupportsIndex | None = None) -> int:
        """
        Bit m set when mode m keeps the state in the kernel.
        """
    def safe_modes_cell(self, i: typing.SupportsInt | typing.SupportsIndex, j: typing.SupportsInt | typing.SupportsIndex, h: typing.SupportsInt | typing.SupportsIndex, s: typing.SupportsInt | typing.SupportsIndex = 0) -> int:
        ...
    def save(self, path: str) -> None:
        ...
    def speed_bin(self, speed: typing.SupportsFloat | typing.SupportsIndex) -> int:
        ...
    def steer_bin(self, steer: typing.SupportsFloat | typing.SupportsIndex) -> int:
        ...
    def successor_table(self) -> dict:
        """
        Entry e = ((h * steer_bins + s) * sub_cells + u) * modes + m (steer_bins here: actuator bins): endpoints[endpoint_start[e]:endpoint_start[e+1]] as (di, dj, h', s') must be in the kernel, checks[...] as (di, dj, f) in the footprint set at fine heading bin f (check_headings bins); usable[s * modes + m] = 0: mode m is never used from actuator bin s (the friction limit).
        """
    @property
    def actuator_bins(self) -> int:
        """
        steer_bins * speed_bins: bins per heading
        """
    @property
    def bbox(self) -> tuple[int, int, int, int]:
        """
        (i0, j0, width, height) of the drivable bounding box [cells]
        """
    @property
    def cell_size(self) -> float:
        ...
    @property
    def empty(self) -> bool:
        ...
    @property
    def headings(self) -> int:
        ...
    @property
    def map_hash(self) -> int:
        ...
    @property
    def modes(self) -> int:
        ...
    @property
    def nx(self) -> int:
        ...
    @property
    def ny(self) -> int:
        ...
    @property
    def origin(self) -> tuple[float, float, float]:
        ...
    @property
    def params(self) -> KernelParams:
        ...
    @property
    def safe(self) -> numpy.typing.NDArray[numpy.bool]:
        """
        bool [nx, ny, headings] copy, [0, 0, :] at the map origin: safe for every steering bin (top speed bin)
        """
    @property
    def speed_bins(self) -> int:
        ...
    @property
    def stats(self) -> dict:
        ...
    @property
    def steer_bins(self) -> int:
        ...
class PurePursuitParams:
    """
    Pure pursuit parameters (SI units).
    """
    def __init__(self, lookahead: typing.SupportsFloat | typing.SupportsIndex = 1.5, wheelbase: typing.SupportsFloat | typing.SupportsIndex = 0.33, max_steer: typing.SupportsFloat | typing.SupportsIndex = 0.4, search_window: typing.SupportsInt | typing.SupportsIndex = 20) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        ...
    @property
    def lookahead(self) -> float:
        """
        target distance along the centerline [m]
        """
    @lookahead.setter
    def lookahead(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_steer(self) -> float:
        """
        steering clip [rad]
        """
    @max_steer.setter
    def max_steer(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def search_window(self) -> int:
        """
        segments searched either side of the last foot point
        """
    @search_window.setter
    def search_window(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def wheelbase(self) -> float:
        """
        [m]
        """
    @wheelbase.setter
    def wheelbase(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class PurePursuit:
    """
    Pure pursuit on a closed centerline; one instance per car (it caches the foot point).
    """
    def __init__(self, centerline: Centerline, params: PurePursuitParams = ...) -> None:
        ...
    def steer(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        Steering command [rad] for a pose; 0 for a non-finite pose.
        """
    @property
    def params(self) -> PurePursuitParams:
        ...
class SupervisorStatus:
    """
    Members:
    
      SAFE : the agent's action is applied exactly as given
    
      INTERVENED : something else is applied: the agent's action clamped (fallback CLAMPED) or a checked safe fallback
    
      NO_SAFE_ACTION : nothing passed the check: stop commanded
    
      INVALID_INPUT : NaN or infinite state, steer or speed: stop commanded
    """
    INTERVENED: typing.ClassVar[SupervisorStatus]
    INVALID_INPUT: typing.ClassVar[SupervisorStatus]
    NO_SAFE_ACTION: typing.ClassVar[SupervisorStatus]
    SAFE: typing.ClassVar[SupervisorStatus]
    __members__: typing.ClassVar[dict[str, SupervisorStatus]]
    @typing.overload
    def __eq__(self, other: SupervisorStatus) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: SupervisorStatus) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class Fallback:
    """
    Members:
    
      NONE
    
      PURE_PURSUIT
    
      NEAREST_MODE
    
      CONTINUE
    
      STOP
    
      CLAMPED
    """
    CLAMPED: typing.ClassVar[Fallback]
    CONTINUE: typing.ClassVar[Fallback]
    NEAREST_MODE: typing.ClassVar[Fallback]
    NONE: typing.ClassVar[Fallback]
    PURE_PURSUIT: typing.ClassVar[Fallback]
    STOP: typing.ClassVar[Fallback]
    __members__: typing.ClassVar[dict[str, Fallback]]
    @typing.overload
    def __eq__(self, other: Fallback) -> bool:
        ...
    @typing.overload
    def __eq__(self, other: typing.Any) -> bool:
        ...
    def __getstate__(self) -> int:
        ...
    def __hash__(self) -> int:
        ...
    def __index__(self) -> int:
        ...
    def __init__(self, value: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __int__(self) -> int:
        ...
    @typing.overload
    def __ne__(self, other: Fallback) -> bool:
        ...
    @typing.overload
    def __ne__(self, other: typing.Any) -> bool:
        ...
    def __repr__(self) -> str:
        ...
    def __setstate__(self, state: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def __str__(self) -> str:
        ...
    @property
    def name(self) -> str:
        ...
    @property
    def value(self) -> int:
        ...
class Decision:
    """
    What the supervisor applies for the next planner period.
    """
    def __repr__(self) -> str:
        ...
    @property
    def fallback(self) -> Fallback:
        ...
    @property
    def intervened(self) -> bool:
        """
        True whenever the applied action is not exactly the agent's
        """
    @property
    def mode(self) -> int:
        """
        kernel mode index for NEAREST_MODE, else -1
        """
    @property
    def speed(self) -> float:
        """
        applied speed [m/s]
        """
    @property
    def status(self) -> SupervisorStatus:
        ...
    @property
    def steer(self) -> float:
        """
        applied steering [rad]
        """
class SupervisorParams:
    """
    How an action is checked: held for ``horizon`` seconds through the vehicle and actuator model at
    the kernel's speed, drivable after every physics step (when ``check_drivable_each_step``) and inside
    the kernel at each of ``kernel_check_times``. ``SupervisorParams.for_kernel(kernel.params)`` gives
    the check matching the kernel's profile.
    """
    check_drivable_each_step: bool
    integrator: Integrator
    pure_pursuit: PurePursuitParams
    @staticmethod
    def for_kernel(kernel_params: KernelParams) -> SupervisorParams:
        ...
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def dt(self) -> float:
        """
        [s]
        """
    @dt.setter
    def dt(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def horizon(self) -> float:
        """
        agent-check rollout [s]
        """
    @horizon.setter
    def horizon(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def kernel_check_times(self) -> list[float]:
        """
        [s]
        """
    @kernel_check_times.setter
    def kernel_check_times(self, arg0: collections.abc.Sequence[typing.SupportsFloat | typing.SupportsIndex]) -> None:
        ...
    @property
    def mode_horizon(self) -> float:
        """
        mode-check rollout [s]
        """
    @mode_horizon.setter
    def mode_horizon(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def period(self) -> float:
        """
        how long one decision is applied [s]
        """
    @period.setter
    def period(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def steer_delay_steps(self) -> int:
        ...
    @steer_delay_steps.setter
    def steer_delay_steps(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class Supervisor:
    """
    Safety supervisor over a viability kernel with pure pursuit on ``centerline`` as first fallback.
    ``supervise`` never raises: a non-finite state or action gives INVALID_INPUT and a stop; an action
    outside what the check certifies (steering beyond ±max_steer; a speed other than the kernel's for a
    constant-speed kernel, outside [0, top speed] for a speed kernel) is checked as clamped and reported
    INTERVENED with fallback CLAMPED.
    """
    def __init__(self, kernel: ViabilityKernel, centerline: Centerline, params: typing.Any = None) -> None:
        ...
    def is_action_safe(self, state: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], steer: typing.SupportsFloat | typing.SupportsIndex, pending_steer: typing.SupportsFloat | typing.SupportsIndex, speed: typing.SupportsFloat | typing.SupportsIndex | None = None) -> bool:
        """
        The agent check alone, with `pending_steer` in the actuator FIFO (speed: default the kernel's top).
        """
    def is_mode_safe(self, state: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], steer: typing.SupportsFloat | typing.SupportsIndex, pending_steer: typing.SupportsFloat | typing.SupportsIndex, speed: typing.SupportsFloat | typing.SupportsIndex | None = None) -> bool:
        """
        The mode check alone: (steer, speed) held for the kernel's transition.
        """
    def reset(self, pending_steer: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        """
        Forget history: the actuator FIFO is assumed to hold `pending_steer`.
        """
    def supervise(self, state: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], steer: typing.SupportsFloat | typing.SupportsIndex, speed: typing.SupportsFloat | typing.SupportsIndex) -> Decision:
        """
        Check the agent's (steer, speed) from the 7-D state; returns the Decision to apply.
        """
    @property
    def params(self) -> SupervisorParams:
        ...
    @property
    def pending_steer(self) -> float:
        ...
    @pending_steer.setter
    def pending_steer(self, arg1: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def speed(self) -> float:
        """
        the kernel's speed: the one certified (constant speed) or the top one [m/s]
        """
    @property
    def speed_modes(self) -> bool:
        """
        True when the kernel has speed modes: the agent's speed is checked as given
        """
class CollisionRule(enum.Enum):
    """
    Collision test applied after every physics step.
    """
    Footprint: typing.ClassVar[CollisionRule]
    Off: typing.ClassVar[CollisionRule]
    TTC: typing.ClassVar[CollisionRule]
    @classmethod
    def __new__(cls, value):
        ...
class LidarParams:
    """
    Scan pattern and ray-marching settings (defaults: f1tenth_gym's, noise off).
    """
    def __init__(self, num_beams: typing.SupportsInt | typing.SupportsIndex = 1080, fov: typing.SupportsFloat | typing.SupportsIndex = 4.7, max_range: typing.SupportsFloat | typing.SupportsIndex = 30.0, eps: typing.SupportsFloat | typing.SupportsIndex = 0.0001, angle_table: typing.SupportsInt | typing.SupportsIndex = 0, noise_std: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    def __repr__(self) -> str:
        ...
    def validate(self) -> None:
        ...
    @property
    def angle_table(self) -> int:
        """
        0: exact beam angles; 2000: f1tenth_gym's quantised angle table
        """
    @angle_table.setter
    def angle_table(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def eps(self) -> float:
        """
        [m]
        """
    @eps.setter
    def eps(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def fov(self) -> float:
        """
        [rad]
        """
    @fov.setter
    def fov(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def max_range(self) -> float:
        """
        [m]
        """
    @max_range.setter
    def max_range(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def noise_std(self) -> float:
        """
        [m]
        """
    @noise_std.setter
    def noise_std(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def num_beams(self) -> int:
        ...
    @num_beams.setter
    def num_beams(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
class Lidar:
    """
    Ray-marching LiDAR over a grid's distance field (noise-free).
    """
    def __init__(self, grid: OccupancyGrid, params: LidarParams = ...) -> None:
        ...
    def beam_angles(self) -> numpy.typing.NDArray[numpy.float64]:
        """
        nominal beam angles relative to the heading [rad]
        """
    def range(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, angle: typing.SupportsFloat | typing.SupportsIndex) -> float:
        """
        range [m] from (x, y) along the world-frame angle
        """
    def scan(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
        """
        all beams from the pose [m]
        """
    def scan_beams(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex, beams: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
        """
        selected beams from the pose [m]
        """
    @property
    def num_beams(self) -> int:
        ...
    @property
    def params(self) -> LidarParams:
        ...
class FootprintCollision:
    """
    The car's rectangle against the occupancy grid.
    """
    def __init__(self, grid: OccupancyGrid, length: typing.SupportsFloat | typing.SupportsIndex = 0.58, width: typing.SupportsFloat | typing.SupportsIndex = 0.31, margin: typing.SupportsFloat | typing.SupportsIndex = 0.0) -> None:
        ...
    def collides(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex) -> bool:
        ...
    @property
    def length(self) -> float:
        ...
    @property
    def width(self) -> float:
        ...
class TtcCollision:
    """
    f1tenth_gym's time-to-collision rule.
    """
    def __init__(self, lidar: LidarParams, half_width: typing.SupportsFloat | typing.SupportsIndex, half_length: typing.SupportsFloat | typing.SupportsIndex, threshold: typing.SupportsFloat | typing.SupportsIndex = 0.005) -> None:
        ...
    def box_distances(self) -> numpy.typing.NDArray[numpy.float64]:
        ...
    def collides(self, scan: typing.Any, speed: typing.SupportsFloat | typing.SupportsIndex) -> bool:
        ...
class SimulatorConfig:
    """
    Everything that fixes the simulator's behaviour.
    """
    collision: CollisionRule
    freeze_on_collision: bool
    integrator: Integrator
    lidar: LidarParams
    vehicle: VehicleParams
    zero_state_on_collision: bool
    def __init__(self) -> None:
        ...
    def validate(self) -> None:
        ...
    @property
    def dt(self) -> float:
        """
        [s]
        """
    @dt.setter
    def dt(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def footprint_margin(self) -> float:
        """
        [m]
        """
    @footprint_margin.setter
    def footprint_margin(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def num_threads(self) -> int:
        ...
    @num_threads.setter
    def num_threads(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def progress_window(self) -> int:
        ...
    @progress_window.setter
    def progress_window(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def steer_delay_steps(self) -> int:
        ...
    @steer_delay_steps.setter
    def steer_delay_steps(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def ttc_half_length(self) -> float:
        """
        [m]; 0: (lf + lr) / 2
        """
    @ttc_half_length.setter
    def ttc_half_length(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def ttc_threshold(self) -> float:
        """
        [s]
        """
    @ttc_threshold.setter
    def ttc_threshold(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class CarStatus:
    """
    Per-car bookkeeping (a copy; see Simulator.set_status).
    """
    collided: bool
    collision: bool
    def __init__(self) -> None:
        ...
    @property
    def lap_start_time(self) -> float:
        """
        [s]
        """
    @lap_start_time.setter
    def lap_start_time(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def laps(self) -> int:
        ...
    @laps.setter
    def laps(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def last_lap_time(self) -> float:
        """
        [s]
        """
    @last_lap_time.setter
    def last_lap_time(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def lateral(self) -> float:
        """
        [m]
        """
    @lateral.setter
    def lateral(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def progress(self) -> float:
        """
        [m]
        """
    @progress.setter
    def progress(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def s(self) -> float:
        """
        [m]
        """
    @s.setter
    def s(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
    @property
    def segment(self) -> int:
        ...
    @segment.setter
    def segment(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def steps(self) -> int:
        ...
    @steps.setter
    def steps(self, arg0: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    @property
    def time(self) -> float:
        """
        [s]
        """
    @time.setter
    def time(self, arg0: typing.SupportsFloat | typing.SupportsIndex) -> None:
        ...
class Simulator:
    """
    N cars on one map, stepped together (vehicle + actuators, collision, LiDAR on request, progress).
    `actions` are (num_cars, 2) float64 [steer rad, speed m/s]. Errors raise ValueError/IndexError.
    """
    INFO_COLUMNS: typing.ClassVar[list] = ['x', 'y', 'steer', 'speed', 'yaw', 'yaw_rate', 'slip', 'collision', 'collided', 'time', 's', 'lateral', 'progress', 'laps', 'last_lap_time', 'steps']
    def __init__(self, grid: OccupancyGrid, centerline: Centerline | None = None, config: SimulatorConfig = ..., num_cars: typing.SupportsInt | typing.SupportsIndex = 1, seed: typing.SupportsInt | typing.SupportsIndex = 0) -> None:
        ...
    def collides_at(self, x: typing.SupportsFloat | typing.SupportsIndex, y: typing.SupportsFloat | typing.SupportsIndex, yaw: typing.SupportsFloat | typing.SupportsIndex) -> bool:
        """
        footprint test of a pose (independent of the rule)
        """
    def info_into(self, out: typing.Annotated[numpy.typing.ArrayLike, numpy.float64]) -> None:
        """
        fill out (num_cars, len(INFO_COLUMNS)) float64 with state and status
        """
    def last_scan(self, car: typing.SupportsInt | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
        """
        copy of the full scan kept by the latest scanning step [m]
        """
    def observe(self, beams: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], range_scale: typing.SupportsFloat | typing.SupportsIndex, clip: bool, obs_out: typing.Annotated[numpy.typing.ArrayLike, numpy.float32]) -> None:
        """
        beams of every car, range / range_scale (clipped to [0, 1]) into obs_out (num_cars, n) float32
        """
    def pending_steer(self, car: typing.SupportsInt | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
        """
        steering commands still in the FIFO, next applied first
        """
    def reset(self, car: typing.SupportsInt | typing.SupportsIndex, state: typing.Any, pending: typing.Any = None) -> None:
        """
        new episode: state (7,), FIFO contents (None: zeros; float; or sequence, next applied first)
        """
    def rng_state(self, car: typing.SupportsInt | typing.SupportsIndex) -> str:
        """
        the car's noise-generator state (text)
        """
    def scan(self, car: typing.SupportsInt | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
        """
        full scan of the car now, noise included [m]
        """
    def scan_beams(self, car: typing.SupportsInt | typing.SupportsIndex, beams: typing.Any) -> numpy.typing.NDArray[numpy.float64]:
        ...
    def seed(self, car: typing.SupportsInt | typing.SupportsIndex, seed: typing.SupportsInt | typing.SupportsIndex) -> None:
        ...
    def set_rng_state(self, car: typing.SupportsInt | typing.SupportsIndex, state: str) -> None:
        ...
    def set_state(self, car: typing.SupportsInt | typing.SupportsIndex, state: typing.Any, pending: typing.Any = None) -> None:
        """
        overwrite state and FIFO, continuing the episode (time, laps, progress)
        """
    def set_status(self, car: typing.SupportsInt | typing.SupportsIndex, status: CarStatus) -> None:
        ...
    def state(self, car: typing.SupportsInt | typing.SupportsIndex) -> numpy.typing.NDArray[numpy.float64]:
        """
        state (7,) [x, y, steer, speed, yaw, yaw_rate, slip]
        """
    def status(self, car: typing.SupportsInt | typing.SupportsIndex) -> CarStatus:
        ...
    def step(self, actions: typing.Any, substeps: typing.SupportsInt | typing.SupportsIndex = 1, full_scan: bool = False, active: typing.Any = None) -> None:
        """
        advance every car (or those with a true `active` flag) `substeps` physics steps; full_scan keeps each step's full scan (last_scan)
        """
    def step_observe(self, actions: typing.Any, substeps: typing.SupportsInt | typing.SupportsIndex, beams: typing.Annotated[numpy.typing.ArrayLike, numpy.int32], range_scale: typing.SupportsFloat | typing.SupportsIndex, clip: bool, obs_out: typing.Annotated[numpy.typing.ArrayLike, numpy.float32], info_out: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], active: typing.Any = None) -> None:
        ...
    @property
    def centerline_length(self) -> float:
        ...
    @property
    def config(self) -> SimulatorConfig:
        ...
    @property
    def has_centerline(self) -> bool:
        ...
    @property
    def num_beams(self) -> int:
        ...
    @property
    def num_cars(self) -> int:
        ...
def actuator_input(steer_cmd: typing.SupportsFloat | typing.SupportsIndex, speed_cmd: typing.SupportsFloat | typing.SupportsIndex, state: typing.Any, params: VehicleParams = ...) -> ActuatorInput:
    """
    Bang-bang steering rate and proportional acceleration for a (steering, speed) command. A non-finite command gives NaN inputs.
    """
def constrain_accel(speed: typing.SupportsFloat | typing.SupportsIndex, accel: typing.SupportsFloat | typing.SupportsIndex, params: VehicleParams = ...) -> float:
    """
    Acceleration after the limits: 0 at v_min/v_max pushing outward, else clipped to [-a_max, a_max*v_switch/v (above v_switch) or a_max].
    """
def constrain_steer_rate(steer: typing.SupportsFloat | typing.SupportsIndex, steer_rate: typing.SupportsFloat | typing.SupportsIndex, params: VehicleParams = ...) -> float:
    """
    Steering rate after the limits: 0 at a steering limit moving outward, else clipped to [sv_min, sv_max].
    """
def dynamics(state: typing.Any, steer_rate: typing.SupportsFloat | typing.SupportsIndex, accel: typing.SupportsFloat | typing.SupportsIndex, params: VehicleParams = ...) -> numpy.typing.NDArray[numpy.float64]:
    """
    State derivative (7,) of the single-track model (kinematic below |v| < 0.5 m/s); the constraints are applied to the inputs first.
    """
def integrate(state: typing.Any, inputs: ActuatorInput, dt: typing.SupportsFloat | typing.SupportsIndex = 0.01, integrator: Integrator = ..., params: VehicleParams = ...) -> numpy.typing.NDArray[numpy.float64]:
    """
    One step of dt under constant actuator inputs; yaw wrapped into [0, 2pi) like f1tenth_gym.
    """
def squared_distance_transform(feature: numpy.ndarray) -> numpy.typing.NDArray[numpy.float32]:
    """
    Exact squared EDT in cells² of a (ny, nx) bool/uint8 array: squared distance from each cell to the nearest non-zero one (+inf when there is none).
    """
def time_supervisor(supervisor: Supervisor, states: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], actions: typing.Annotated[numpy.typing.ArrayLike, numpy.float64], calls: typing.SupportsInt | typing.SupportsIndex = 1000000) -> dict:
    """
    Benchmark: time `calls` supervise() calls in C++ (GIL released), cycling through the inputs;
    actions are (steer, speed[, pending steer]) rows.
    """
KINEMATIC_SPEED: float = 0.5
MAX_STEER_DELAY: int = 8
__version__: str = '0.2.0'
