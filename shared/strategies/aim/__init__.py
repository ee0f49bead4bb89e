"""AIM: first-come-first-served reservations of space-time tiles (Dresner & Stone, JAIR 31, 2008).

The pure core only (issue 12): ``params`` (``AimParams``), ``trajectory`` (the reserved profile),
``tiles`` (the tiling and each movement's tile table), ``manager`` (``ReservationGrid``: requests,
decisions, release, expiry). Not yet a registered strategy: the vehicle side and the
intersection-manager service build on this.
"""
