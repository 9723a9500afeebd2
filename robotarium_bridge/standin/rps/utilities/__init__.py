"""The stand-in's utilities: what the real simulator's initialization phase uses (misc, controllers,
barrier_certificates), with the real names, keywords and defaults."""
