"""Ground-truth worlds and task files.

* :mod:`.model` -- :class:`World` and :func:`load_world` (dispatch on the extension)
* :mod:`.stage` -- Stage worldfiles; :mod:`.mapserver` -- ROS map_server YAML maps;
  :mod:`.image` -- plain PNG/PGM bitmaps
* :mod:`.generate` -- the project's cave and emporium generators, Stage writer
* :mod:`.tasks` -- assistance task files; :mod:`.info` -- areas and relay counts
"""

from .model import World, load_world
from .tasks import TaskSpec, load_tasks, random_tasks, save_tasks

__all__ = ["World", "load_world", "TaskSpec", "load_tasks", "random_tasks", "save_tasks"]
