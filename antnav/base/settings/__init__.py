"""Every setting of a run in one place: the config classes with their defaults beside their
fields (world_config.py: WorldConfig and BodyConfig; brain_config.py: BrainConfig and
BodyInfo; field_config.py: FieldConfig), profiles that compose them (profiles.py), profile
files (files.py) and the checks that turn plain data into them (checks.py). The built-in
profiles' TOML files are in antnav/profiles/; ``default`` is the classes' defaults.

    from antnav.base.settings import BrainConfig, load_profile
    BrainConfig().population        # 100
    load_profile("legacy").brain    # a BrainConfig
"""

from .brain_config import BodyInfo, BrainConfig
from .checks import ProfileError, config_from_dict
from .field_config import FieldConfig
from .profiles import (
    DEFAULT,
    TABLES,
    Profile,
    apply_overrides,
    builtin_names,
    default_run_config,
    load_profile,
)
from .world_config import BodyConfig, WorldConfig

__all__ = ["DEFAULT", "TABLES", "BodyConfig", "BodyInfo", "BrainConfig", "FieldConfig",
           "Profile", "ProfileError", "WorldConfig", "apply_overrides", "builtin_names",
           "config_from_dict", "default_run_config", "load_profile"]
