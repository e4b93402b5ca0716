/* pvm: the thesis's PVM (inertia only) for kilolib.
 * The rules and compile-time options are in lib/pvm_family.c. */
#define PVM_ALGORITHM PVM_ALG_PVM
#include "lib/pvm_family.c"
