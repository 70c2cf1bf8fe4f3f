"""The core layer: notation, spatial algebra, errors, numerical policy and result types.

Nothing here knows a robot or imports Pinocchio: every other layer builds on these names
(``docs/architecture.md``).
"""
