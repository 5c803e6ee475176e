"""hipmj: fluid-film lubrication in total hip replacements.

Data flows one way: config -> grid/velocity -> film solve -> forces -> integrator/model
-> outputs. SI units everywhere inside the package.
"""
__version__ = "0.1.0"
