"""The sb3-mavsn suite data: frozen task sets (``tasks/``) and one spec per registered id.

This folder is installed as the package ``sb3_mavsn.suite`` (see ``setup.cfg``), so it is
never a top-level ``envs`` package in site-packages.
"""
