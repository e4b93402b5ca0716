/* rw_pvm: RW-PVM, the roulette-wheel pseudo-vector motion the thesis proposes, for kilolib.
 * The rules and compile-time options are in lib/pvm_family.c. */
#define PVM_ALGORITHM PVM_ALG_RWPVM
#include "lib/pvm_family.c"
