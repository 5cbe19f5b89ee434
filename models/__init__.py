"""The models of drake-occl, shipped as the Drake package ``drake_occl_models``.

This folder is also a Python package so that an installed drake-occl (editable
or not) can find it; it holds no code.
"""
