"""The built-in kinds of parts (:mod:`mountopt.description.kinds`): each module declares
one kind's sections, checks and what the model, solvers and drawing ask of it."""
