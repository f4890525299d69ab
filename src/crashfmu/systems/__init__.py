"""Coupled systems: vehicle (CrashPulse), belt and occupant FMUs run together.

``ssp`` defines, writes and reads SSP 1.0 systems; ``master`` runs them, with the project's
own master on fmpy or with libcosim; ``metrics`` gives what restraint engineers read.
"""
