/* cpvm: the thesis's CPVM (adds the robot's own memory) for kilolib.
 * The rules and compile-time options are in lib/pvm_family.c. */
#define PVM_ALGORITHM PVM_ALG_CPVM
#include "lib/pvm_family.c"
