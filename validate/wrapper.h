/* The MuJoCo C API as installed by Debian's libmujoco-dev (2.2.2). */
#include <mujoco/mujoco.h>
