"""Published reference values of the built-in examples, in one place: the examples' figures overlay
them and the verification tests assert against them.

>>> DEEP_ARCH_LIMIT_LOAD
8.97
>>> DEEP_ARCH_VERTICAL.shape[1], DEEP_ARCH_HORIZONTAL.shape[1]
(2, 2)
"""

from __future__ import annotations

import numpy as np

__all__ = ["DEEP_ARCH_SOURCE", "DEEP_ARCH_LIMIT_LOAD", "DEEP_ARCH_VERTICAL", "DEEP_ARCH_HORIZONTAL"]

#: where the deep arch's values come from
DEEP_ARCH_SOURCE = ("DaDeppo & Schmidt, J. Appl. Mech. 42 (1975) 894-896; Simo & Vu-Quoc, "
                    "Comput. Methods Appl. Mech. Engrg. 58 (1986) 79-116, sec. 7.3")

#: the clamped-hinged deep arch's limit load P_cr R^2 / EI (DaDeppo & Schmidt 1975, the inextensible
#: elastica; Simo & Vu-Quoc 1986 reproduce it: 905.28 for EI = 1e6, R = 100)
DEEP_ARCH_LIMIT_LOAD = 8.97

# DaDeppo & Schmidt's load-deflection curves of the apex, each row (deflection / R, load factor
# P R^2 / EI), through the limit point and past it: every third point of their digitisation in
# AeroBeams.jl (test/referenceData/pinnedClampedArch).
#: the apex's vertical deflection (down) against the load factor
DEEP_ARCH_VERTICAL = np.array(
    [[0, 0.02471, 0.04878, 0.0797, 0.1099, 0.1417, 0.1846, 0.2487, 0.307, 0.3738, 0.4599, 0.5487, 0.6406, 0.7257,
      0.816, 0.9103, 0.9922, 1.052, 1.106, 1.149, 1.181, 1.194, 1.198],
     [0, 0.6328, 1.214, 1.856, 2.362, 2.845, 3.358, 3.933, 4.361, 4.79, 5.296, 5.779, 6.27, 6.712, 7.192, 7.762,
      8.276, 8.628, 8.895, 8.936, 8.566, 8.105, 7.696]]).T
#: the apex's horizontal deflection (towards the hinge) against the load factor
DEEP_ARCH_HORIZONTAL = np.array(
    [[0, 0.01725, 0.04186, 0.06444, 0.1005, 0.1427, 0.1921, 0.25, 0.3193, 0.3881, 0.4565, 0.5136, 0.5535, 0.5782,
      0.5931, 0.618, 0.6342, 0.6413],
     [0, 0.7603, 1.471, 1.996, 2.588, 3.168, 3.76, 4.33, 4.898, 5.513, 6.245, 6.971, 7.723, 8.361, 8.795, 8.899,
      8.424, 7.611]]).T
