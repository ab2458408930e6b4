from motion.rigs.retarget import *  # noqa: F401,F403 - split into modules in the next commit
from motion.rigs.retarget import CANONICAL_NAMES, FEET, HIPS, NAME_MAPS  # noqa: F401
