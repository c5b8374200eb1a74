// ea: emission-absorption (Max 1995). The emitted colour is the transfer
// function's colour; nothing is lit. Reference: tests/reference/.
vec3 shade(vec3 color, vec3 xWorld, vec3 pIndex, vec3 toEye, SlotCell cell) {
    return color;
}
