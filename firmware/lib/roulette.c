/*
 * RW-PVM's roulette wheel, included by lib/pvm_family.c: a 16-bit draw from two rand_hard()
 * bytes (high first) picks factor k when (u * total) >> 16 falls in k's share of the total
 * weight of the available factors. An unavailable factor gets no share (its weight goes to
 * the others in proportion to theirs); available factors that all weigh 0 share equally.
 * sim_backend/controllers/roulette.py draws the same way.
 */
enum { FACTOR_MOMENTUM, FACTOR_COGNITIVE, FACTOR_SOCIAL };

static inline uint8_t roulette_spin(uint8_t social_available)
{
    uint32_t u = (uint32_t)rand_hard() << 8;
    u |= rand_hard();
    uint32_t wm = PVM_W_MOMENTUM, wc = PVM_W_COGNITIVE;
    uint32_t ws = social_available ? PVM_W_SOCIAL : 0;
    if (wm + wc + ws == 0) {
        wm = wc = 1;
        ws = social_available ? 1 : 0;
    }
    uint32_t pick = (u * (wm + wc + ws)) >> 16;
    if (pick < wm)
        return FACTOR_MOMENTUM;
    if (pick < wm + wc)
        return FACTOR_COGNITIVE;
    return FACTOR_SOCIAL;
}
