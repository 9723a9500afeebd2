"""A local stand-in for the Robotarium's ``rps`` package (current API "V2"), written from the real V2
simulator's documented behaviour (REFERENCE.md sections 4 and 4b), for rehearsing submission packages.
Never shipped in a package. It runs on the servers' Python (3.10) with numpy, scipy, cvxopt and matplotlib.
"""
