"""antnav.pheromone: the shared stigmergic field (pure), its journal and the Zenoh store.

This folder is the package ``antnav.pheromone`` (antnav/pheromone links here) and has no other
name: imported as plain ``pheromone`` (from the repository's root, say) it refuses, so no module
is ever loaded twice under two names (docs/ARCHITECTURE.md).
"""

from antnav.base.names import refuse_other_names

refuse_other_names(__name__, "antnav.pheromone")
