"""antnav.robot: one robot's navigation system: rules, evolution, the brain, its Zenoh node.

This folder is the package ``antnav.robot`` (antnav/robot links here) and has no other
name: imported as plain ``robot`` (from the repository's root, say) it refuses, so no module
is ever loaded twice under two names (docs/ARCHITECTURE.md).
"""

from antnav.base.names import refuse_other_names

refuse_other_names(__name__, "antnav.robot")
