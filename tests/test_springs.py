"""The spring laws far from rest."""


def test_absurd_deflections_overflow_to_infinity_instead_of_raising():
    """A diverging state must end its simulation (as not_finite or work_limit), not raise: every
    law's force, energy and stiffness are infinite (with the deflection's sign) far out."""
    import math

    from hopper_pin.model.springs import LAWS

    for law in LAWS.values():
        for d in (1e3, -1e3, 1e200, -1e200):
            force = law.force(d, 2.0)
            assert math.isinf(force) or abs(force) > 1e3, (law.name, d)
            assert math.copysign(1.0, force) == math.copysign(1.0, d)
            assert law.potential(d, 2.0) > 0 and law.stiffness(d, 2.0) > 0
