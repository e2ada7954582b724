"""The built-in kinds of controller and truth plant, one module each.

Each module defines its kind's settings and how it is built, and registers the kind
(:mod:`studies.registry`); the registries import every module here the first time they are
read, so no list of them is kept anywhere. A new kind is a new module here, and nothing
else: no other module names a kind. ``studies.registry.CONTROLLERS.names()`` and
``PLANTS.names()`` list what is registered; each module's docstring says what its kind is.
"""
