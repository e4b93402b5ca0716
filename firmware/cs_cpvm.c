/* cs_cpvm: the thesis's CS-CPVM (S-CPVM with cumulative success) for kilolib.
 * The rules and compile-time options are in lib/pvm_family.c. */
#define PVM_ALGORITHM PVM_ALG_CSCPVM
#include "lib/pvm_family.c"
