"""antnav.world: the world server: arena, physics (pymunk), sensing, events, statistics.

This folder is the package ``antnav.world`` (antnav/world links here) and has no other
name: imported as plain ``world`` (from the repository's root, say) it refuses, so no module
is ever loaded twice under two names (docs/ARCHITECTURE.md).
"""

from antnav.base.names import refuse_other_names

refuse_other_names(__name__, "antnav.world")
