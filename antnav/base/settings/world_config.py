"""Configuration of the simulated body and the world's physics and event rules.

Each number says where it comes from: **paper** (Cazangi et al. 2005, with the
section) or **chosen** (the paper is silent; docs/CONFIG.md gives the reason,
docs/DESIGN.md how the paper is read). Angles are degrees; in the body frame + is to the
left of the heading (counter-clockwise, the mathematical convention). Lengths are d.u.
(1 d.u. = 1 mm). Each field's default is the value written beside it, which is the
``default`` profile's; the comment above it says what it is and why.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass(frozen=True)
class BodyConfig:
    # chosen: Khepera II is 70 mm across.
    radius: float = 35.0
    # chosen: Khepera layout (KiKS, Enki): 0 = left, 2-3 front, 5 = right, 6-7 rear.
    sensor_directions: tuple[float, ...] = (90.0, 45.0, 10.0, -10.0, -45.0, -90.0, 180.0,
                                            180.0)
    # chosen: where each sensor sits on the rim; the rear pair is offset sideways.
    sensor_mounts: tuple[float, ...] = (90.0, 45.0, 10.0, -10.0, -45.0, -90.0, 160.0,
                                        -160.0)
    # chosen: Khepera IR is 10-bit; 0 beyond range, 1023 touching.
    ir_max: int = 1023
    ir_range: float = 100.0
    # chosen: reading = ir_max * (1 - d / ir_range) ** ir_exponent, smooth and monotone.
    ir_exponent: float = 2.0
    # chosen: one peak of a few hundred, as Figure 3's RA; 0 = dark.
    light_max: int = 500
    # chosen: intensity halves at this distance from the sensor: 1 / (1 + (d / d_half)^2).
    # The default profile: 3,000 d.u., the target visible across the arena (calibrated on the
    # pheromone-off arm, docs/research/second-search.md; first-search: 1,500); legacy and
    # literal: 200.
    light_half_distance: float = 3000.0
    # chosen: angular sensitivity cos(off-axis angle) ** light_exponent, 0 behind the sensor.
    light_exponent: float = 1.0
    # reading (the paper is silent on what the light sensors see through):
    # False: obstacles do not shadow the target, so the gradient exists everywhere (our first
    # choice); True: a light sensor whose line to the target crosses an obstacle reads 0.
    light_blocked: bool = False
    # paper, section 2: direction adjustment from -15 (counter-clockwise) to +15 (clockwise).
    max_turn: float = 15.0
    # chosen: 0.5..4 d.u. per step in steps of 0.5, starting at 2.
    min_speed: float = 0.5
    max_speed: float = 4.0
    speed_step: float = 0.5
    start_speed: float = 2.0
    # chosen: the longest retrace the body accepts (the paper's brain asks for 10).
    max_retrace: int = 10

    def announce(self) -> dict:
        """What a brain is told of this body (``body`` in WorldInfo, docs/PROTOCOL.md)."""
        return {"ir_max": self.ir_max, "light_max": self.light_max,
                "light_directions": list(self.sensor_directions), "max_turn": self.max_turn,
                "max_retrace": self.max_retrace}


CAPTURE_MODES = ("centre", "light")
RETRACE_MODES = ("jump", "ticks")


@dataclass(frozen=True)
class WorldConfig:
    body: BodyConfig = field(default_factory=BodyConfig)
    # chosen: a collision is a gap under 2 d.u. between robot and obstacle (paper: "a threshold").
    collision_gap: float = 2.0
    # chosen: a capture is the robot centre within 50 d.u. of its current target's centre.
    capture_radius: float = 50.0
    # reading, paper 3.1.3.1.2: "The evaluation of D(r) (consequent RD) is given
    # by the sensor that detected the capture". chosen: "centre" (today's: the centre within
    # capture_radius of the target). "light": a capture when any light sensor's reading of
    # the current target reaches capture_light_threshold, i.e. a light sensor detects it.
    capture_mode: str = "centre"
    # chosen: 456, the brightest reading a front sensor of a robot driving straight at its
    # target gets under legacy's light model (light_half_distance 200, light_exponent 1),
    # at a centre distance of about 67. The reading rises, peaks and falls again on the way
    # in (close up the front sensors see the target off their axes): 424, the reading at
    # the centre capture's 50, is first reached about 110 away, and no threshold above 456
    # is ever reached head-on. So 456 captures nearest to capture_radius; a sensor pointing
    # straight at the target reaches it about 97 from the centre. Another light model wants
    # its own value: world.sensing.facing_light_peak, tools/light_table.py.
    capture_light_threshold: int = 456
    # chosen: two robots are in contact when their bodies are closer than this gap.
    contact_gap: float = 2.0
    # chosen: physics substeps per tick, so contact impulses push bodies back out of walls
    # and each other within the tick (one step of dt = 1 leaves a whole move of overlap).
    substeps: int = 4
    # chosen: publish progress every this many ticks.
    status_every: int = 100
    # reading, paper 3.2: "Immediately after the collision, the robot repeats
    # backwardly the last 10 movements, marking each discrete point of the trajectory
    # (performed just before the collision) with repulsive pheromone." chosen: "jump"
    # (today's: the body is put back along its undo stack in one tick, heading unchanged).
    # "ticks": one tick per undone movement, driven through the physics (other robots still
    # block it), heading and speed restored to what they were before that movement; the
    # robot's turn and speed commands are ignored while the retrace lasts.
    retrace_mode: str = "jump"

    def __post_init__(self) -> None:
        if self.capture_mode not in CAPTURE_MODES:
            raise ValueError(f"capture_mode {self.capture_mode!r}: one of {CAPTURE_MODES}")
        if self.retrace_mode not in RETRACE_MODES:
            raise ValueError(f"retrace_mode {self.retrace_mode!r}: one of {RETRACE_MODES}")
        if not 0 < self.capture_light_threshold <= self.body.light_max:
            raise ValueError(f"capture_light_threshold {self.capture_light_threshold}: "
                             f"needs 1..light_max ({self.body.light_max})")

    def to_dict(self) -> dict:
        return asdict(self)
