"""Research probes: runs recorded tick by tick, and what they show about the paper's
figures (docs/research). Each probe is a command:

    python -m antnav.experiments.probes.table3 --help
    python -m antnav.experiments.probes.learnable --help
"""
