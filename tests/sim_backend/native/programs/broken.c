/* Does not compile. */
#include <kilolib.h>
int main(void) { kilo_init() return 0; }
