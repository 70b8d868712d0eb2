"""antnav's base: what every component and program stands on and nothing of theirs imports.

The wire protocol (:mod:`antnav.base.protocol`), the Zenoh transport and its security, the
settings' checking and profile files, the compiled-kernel switch and the terminal helpers.
Installed as ``antnav.base`` (pyproject.toml maps this folder there); it imports no
component and no program.
"""
