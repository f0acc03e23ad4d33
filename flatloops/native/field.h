/* The custom numeric field a flatloops passive callback reads its indices and constants from
 * (hydrodynamics.c, rov_hydrodynamics.c, joint_friction.c; each names its field, its size and its
 * layout version). The cache key of a compiled kernel covers this header too
 * (flatloops/native/__init__.py), so that editing it rebuilds every kernel. */

#ifndef FLATLOOPS_FIELD_H
#define FLATLOOPS_FIELD_H

#include <string.h>

#include <mujoco/mjmodel.h>

/* The field `name` of `m`, or NULL when the model has none, a smaller one, or another layout
 * (its first entry) than `layout`. */
static const mjtNum *flatloops_field(const mjModel *m, const char *name, int size, double layout) {
  for (int i = 0; i < m->nnumeric; ++i)
    if (strcmp(m->names + m->name_numericadr[i], name) == 0) {
      if (m->numeric_size[i] < size) return 0;
      const mjtNum *p = m->numeric_data + m->numeric_adr[i];
      return p[0] == layout ? p : 0;
    }
  return 0;
}

#endif
