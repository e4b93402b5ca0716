/* s_cpvm: the thesis's S-CPVM (adds neighbours' knowledge) for kilolib.
 * The rules and compile-time options are in lib/pvm_family.c. */
#define PVM_ALGORITHM PVM_ALG_SCPVM
#include "lib/pvm_family.c"
