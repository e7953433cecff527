"""The frequency and time methods' fits, shared by both (``method="freq"`` and ``"time"``).

The two methods differ only in the weights of one residual: ``freq`` weights
each DFT bin by its measured noise up to ``f_max_hz``; ``time`` weights every
bin equally (the least-squares fit of the force trace, by Parseval's identity).

* :mod:`rig.identify.methods.residual` - one recording's weighted, transient-free
  residual, its lack-of-fit test and the least-squares solve;
* :mod:`rig.identify.methods.eq8_fit` - one recording's Eq. (8) fit (rates, G0,
  delay, sign) and its start;
* :mod:`rig.identify.methods.joint` - the exact model (Eq. 7) fitted to every
  recording at once: ki, kp, B, C, beta and k (Eq. 16).
"""
