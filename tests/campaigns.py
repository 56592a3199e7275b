"""Campaign files the system tests share."""

#: A Newton campaign on the linear bench, its service target, a 6 s identification;
#: ``{iterations}`` to fill in.
LINEAR = """
[rig]
bench = "linear"

[target]
service = true

[model]
taps = 200
seconds = 6.0

[method]
name = "newton"

[run]
iterations = {iterations}
"""
