/* A program without main(). */
#include <kilolib.h>
void loop(void) {}
