# The typed face of antnav for type checkers: __init__.py loads these names on first use
# (its _LAZY map), which a checker would see as Any. Each is re-exported from the module
# that holds it; tests/test_typing.py holds this list equal to _LAZY.
from .api import run as run
from .base.settings import Profile as Profile
from .base.settings import apply_overrides as apply_overrides
from .base.settings import load_profile as load_profile
from .experiments.sweep import sweep as sweep
from .experiments.sweep_table import SweepResult as SweepResult
from .robot.controller import Command as Command
from .robot.controller import Controller as Controller
from .robot.serving import serve as serve
from .runs import FieldMap as FieldMap
from .runs import PartialRunWarning as PartialRunWarning
from .runs import Run as Run
from .runs import RunFolderError as RunFolderError
from .swarm import Swarm as Swarm
from .tables import Table as Table
from .world.scenario import Pose as Pose
from .world.scenario import Rect as Rect
from .world.scenario import Scenario as Scenario
from .world.scenario import ScenarioError as ScenarioError
from .world.scenario import Target as Target
from .world.scenario import load_scenario as load_scenario

__version__: str
