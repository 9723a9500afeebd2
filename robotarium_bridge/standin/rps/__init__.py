"""A local stand-in for the Robotarium's ``rps`` package (current API "V2"), written from its documented
behaviour (REFERENCE.md section 4), for rehearsing submission packages. Never shipped in a package."""
