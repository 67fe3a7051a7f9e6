# S(f) = 0: the base strategies.
name: none
