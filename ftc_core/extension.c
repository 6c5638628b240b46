/* The fixed body of a robot's CPython extension.  ftc_core/extension.py writes the robot's
 * source as: its header and limits (FTC_ARG_MAX, FTC_RES_MAX, FTC_IW_MAX, FTC_W_MAX),
 * extension_ports.c and this file, then one ftc_spec per generated function (from manifest.json) and PyInit_<module>.
 *
 * Each generated function becomes a Function object called with the fast-call convention:
 *   f(a0, a1, ..., out=None)   one point: every input of its manifest shape; or, when input 0
 *                              has a leading axis, k points in one loop over the C function,
 *                              inputs of shape (k, ...) or without the axis (shared by all k).
 *   f.batch(a0, ..., out=None) always k points.
 * Inputs are checked in extension_ports.c, with the argument named in the error (shape, numeric, finite
 * unless the manifest says nonfinite_ok); float64 C-contiguous arrays are read in place, others
 * converted once.  Outputs are new arrays, or the caller's `out` (one array, or a tuple for
 * several outputs) so that a loop allocates nothing. */

/* Outputs (new or the caller's), the C call(s), the result: one array or a tuple. */
static PyObject* evaluate(const ftc_spec* spec, ftc_input* ins, npy_intp count, int batch,
                          PyObject* out) {
  PyObject* outs[FTC_RES_MAX];
  double* data[FTC_RES_MAX];
  const casadi_real* arg[FTC_ARG_MAX];
  casadi_real* res[FTC_RES_MAX];
  casadi_int iw[FTC_IW_MAX + 1];
  casadi_real w[FTC_W_MAX + 1];
  PyObject* seq = NULL;
  PyObject* result = NULL;
  npy_intp k, dims[3];
  int i, j, status = 0;
  for (j = 0; j < spec->n_out; ++j) outs[j] = NULL;
  if (out != NULL && out != Py_None) {
    if (spec->n_out == 1) {
      if ((data[0] = take_out(out, &spec->out[0], count, batch, 0, 0, ins, spec)) == NULL)
        return NULL;
      Py_INCREF(out);
      outs[0] = out;
    } else {
      seq = PySequence_Fast(out, "argument 'out': expected a tuple of arrays, one per output");
      if (seq == NULL) return NULL;
      if (PySequence_Fast_GET_SIZE(seq) != spec->n_out) {
        PyErr_Format(PyExc_ValueError, "argument 'out': expected %d arrays, got %ld", spec->n_out,
                     (long)PySequence_Fast_GET_SIZE(seq));
        goto done;
      }
      for (j = 0; j < spec->n_out; ++j) {
        PyObject* o = PySequence_Fast_GET_ITEM(seq, j);
        if ((data[j] = take_out(o, &spec->out[j], count, batch, j, 1, ins, spec)) == NULL)
          goto done;
        Py_INCREF(o);
        outs[j] = o;
      }
    }
  } else {
    for (j = 0; j < spec->n_out; ++j) {
      int ndim = port_dims(&spec->out[j], dims, batch);
      if (batch) dims[0] = count;
      if ((outs[j] = PyArray_SimpleNew(ndim, dims, NPY_DOUBLE)) == NULL) goto done;
      data[j] = (double*)PyArray_DATA((PyArrayObject*)outs[j]);
    }
  }
  for (i = 0; i < FTC_ARG_MAX; ++i) arg[i] = NULL;
  for (j = 0; j < FTC_RES_MAX; ++j) res[j] = NULL;
  if (!batch) {
    for (i = 0; i < spec->n_in; ++i) arg[i] = ins[i].data;
    for (j = 0; j < spec->n_out; ++j) res[j] = data[j];
    status = spec->eval(arg, res, iw, w, 0);
  } else {
    PyThreadState* state = count >= FTC_NOGIL_COUNT ? PyEval_SaveThread() : NULL;
    for (k = 0; k < count && !status; ++k) {
      for (i = 0; i < spec->n_in; ++i) arg[i] = ins[i].data + k * ins[i].stride;
      for (j = 0; j < spec->n_out; ++j) res[j] = data[j] + k * port_size(&spec->out[j]);
      status = spec->eval(arg, res, iw, w, 0);
    }
    if (state) PyEval_RestoreThread(state);
  }
  if (status) {
    PyErr_Format(PyExc_RuntimeError, "%s returned an error", spec->name);
    goto done;
  }
  if (spec->n_out == 1) {
    result = outs[0];
    outs[0] = NULL;
  } else if ((result = PyTuple_New(spec->n_out)) != NULL) {
    for (j = 0; j < spec->n_out; ++j) {
      PyTuple_SET_ITEM(result, j, outs[j]);
      outs[j] = NULL;
    }
  }
done:
  for (j = 0; j < spec->n_out; ++j) Py_XDECREF(outs[j]);
  Py_XDECREF(seq);
  return result;
}

/* Positional inputs and the one keyword, out. */
static int parse(const ftc_spec* spec, PyObject* const* args, Py_ssize_t nargs, PyObject* kwnames,
                 PyObject** out) {
  Py_ssize_t i, nkw = kwnames ? PyTuple_GET_SIZE(kwnames) : 0;
  *out = NULL;
  for (i = 0; i < nkw; ++i) {
    PyObject* key = PyTuple_GET_ITEM(kwnames, i);
    if (PyUnicode_CompareWithASCIIString(key, "out") != 0) {
      PyErr_Format(PyExc_TypeError, "%s() got an unexpected keyword argument '%U'", spec->name, key);
      return -1;
    }
    *out = args[nargs + i];
  }
  if (nargs != spec->n_in) {
    char names[512];
    size_t used = 0;
    int j;
    names[0] = 0;
    for (j = 0; j < spec->n_in && used < sizeof names; ++j)
      used += (size_t)snprintf(names + used, sizeof names - used, "%s%s", j ? ", " : "",
                               spec->in[j].name);
    PyErr_Format(PyExc_TypeError, "%s takes %d arguments (%s), got %ld", spec->name, spec->n_in,
                 names, (long)nargs);
    return -1;
  }
  return 0;
}

/* Check every input (shapes first, then finiteness, in argument order) and evaluate.
 * batch < 0: decided by input 0's leading axis. */
static PyObject* call(const ftc_spec* spec, PyObject* const* args, Py_ssize_t nargs,
                      PyObject* kwnames, int batch) {
  ftc_input ins[FTC_ARG_MAX];
  PyObject* out;
  PyObject* result = NULL;
  PyArrayObject* first = NULL;
  npy_intp count = 1;
  int i, taken = 0;
  if (parse(spec, args, nargs, kwnames, &out)) return NULL;
  if (batch < 0 || batch) {
    /* input 0's leading axis decides (and gives the count); numbers are single points */
    if (!(batch < 0 && take_number(args[0], &spec->in[0], &ins[0]))) {
      if ((first = as_doubles(args[0], spec->in[0].name)) == NULL) return NULL;
      if (batch < 0) batch = PyArray_NDIM(first) == port_ndim(&spec->in[0]) + 1;
      if (batch && PyArray_NDIM(first) > 0) count = PyArray_DIMS(first)[0];
    } else {
      batch = 0;
    }
  }
  for (i = 0; i < spec->n_in; ++i, ++taken) {
    PyObject* obj = i == 0 && first ? (PyObject*)first : args[i];
    if ((batch ? take_batch(obj, &spec->in[i], &ins[i], count)
               : take_single(obj, &spec->in[i], &ins[i])) != 0)
      goto done;
  }
  for (i = 0; i < spec->n_in; ++i)
    if (spec->in[i].finite && check_finite(&spec->in[i], &ins[i], count, batch)) goto done;
  result = evaluate(spec, ins, batch ? count : 1, batch, out);
done:
  for (i = 0; i < taken; ++i) Py_XDECREF(ins[i].array);
  Py_XDECREF(first);
  return result;
}

/* --- the Function type ----------------------------------------------------------------- */
typedef struct {
  PyObject_HEAD
  vectorcallfunc vectorcall;
  const ftc_spec* spec;
  PyObject* name;
  PyObject* doc;
  PyObject* inputs;            /* ((name, shape), ...) */
  PyObject* outputs;
} FunctionObject;

static PyObject* function_vectorcall(PyObject* self, PyObject* const* args, size_t nargsf,
                                     PyObject* kwnames) {
  return call(((FunctionObject*)self)->spec, args, PyVectorcall_NARGS(nargsf), kwnames, -1);
}

static PyObject* function_batch(PyObject* self, PyObject* const* args, Py_ssize_t nargs,
                                PyObject* kwnames) {
  return call(((FunctionObject*)self)->spec, args, nargs, kwnames, 1);
}

static void function_dealloc(PyObject* self) {
  FunctionObject* f = (FunctionObject*)self;
  Py_XDECREF(f->name);
  Py_XDECREF(f->doc);
  Py_XDECREF(f->inputs);
  Py_XDECREF(f->outputs);
  Py_TYPE(self)->tp_free(self);
}

static PyObject* function_repr(PyObject* self) {
  return PyUnicode_FromFormat("<generated function %U>", ((FunctionObject*)self)->name);
}

static PyMethodDef function_methods[] = {
  {"batch", (PyCFunction)(void (*)(void))function_batch, METH_FASTCALL | METH_KEYWORDS,
   "batch(*inputs, out=None): k points in one C loop; inputs (k, ...) or shared."},
  {NULL, NULL, 0, NULL}
};

static PyMemberDef function_members[] = {
  {"name", T_OBJECT, offsetof(FunctionObject, name), READONLY, "the C function's name"},
  {"doc", T_OBJECT, offsetof(FunctionObject, doc), READONLY, "the manifest's description"},
  {"__doc__", T_OBJECT, offsetof(FunctionObject, doc), READONLY, NULL},
  {"inputs", T_OBJECT, offsetof(FunctionObject, inputs), READONLY, "((name, shape), ...)"},
  {"outputs", T_OBJECT, offsetof(FunctionObject, outputs), READONLY, "((name, shape), ...)"},
  {NULL, 0, 0, 0, NULL}
};

static PyTypeObject FunctionType = {
  PyVarObject_HEAD_INIT(NULL, 0)
  .tp_name = "ftc_core.GeneratedFunction",
  .tp_basicsize = sizeof(FunctionObject),
  .tp_dealloc = function_dealloc,
  .tp_vectorcall_offset = offsetof(FunctionObject, vectorcall),
  .tp_repr = function_repr,
  .tp_call = PyVectorcall_Call,
  .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL,
  .tp_doc = "A generated C function: f(*inputs, out=None), f.batch(*inputs, out=None).",
  .tp_methods = function_methods,
  .tp_members = function_members,
};

static PyObject* ports(const ftc_port* p, int count) {
  PyObject* tuple = PyTuple_New(count);
  int i;
  for (i = 0; tuple && i < count; ++i) {
    PyObject* entry = p[i].cols == 1
        ? Py_BuildValue("(s(n))", p[i].name, (Py_ssize_t)p[i].rows)
        : Py_BuildValue("(s(nn))", p[i].name, (Py_ssize_t)p[i].rows, (Py_ssize_t)p[i].cols);
    if (entry == NULL) {
      Py_DECREF(tuple);
      return NULL;
    }
    PyTuple_SET_ITEM(tuple, i, entry);
  }
  return tuple;
}

static PyObject* new_function(const ftc_spec* spec) {
  FunctionObject* f = PyObject_New(FunctionObject, &FunctionType);
  if (f == NULL) return NULL;
  f->vectorcall = function_vectorcall;
  f->spec = spec;
  f->name = PyUnicode_FromString(spec->name);
  f->doc = PyUnicode_FromString(spec->doc);
  f->inputs = ports(spec->in, spec->n_in);
  f->outputs = ports(spec->out, spec->n_out);
  if (!f->name || !f->doc || !f->inputs || !f->outputs) {
    Py_DECREF(f);
    return NULL;
  }
  return (PyObject*)f;
}

/* The module: `functions`, {name without the robot prefix: Function}. */
static PyObject* make_module(PyModuleDef* def, const ftc_spec* specs, int count, size_t prefix) {
  PyObject *module, *functions;
  int i;
  import_array();
  if (PyType_Ready(&FunctionType) < 0) return NULL;
  if ((module = PyModule_Create(def)) == NULL) return NULL;
  if ((functions = PyDict_New()) == NULL || PyModule_AddObject(module, "functions", functions)) {
    Py_XDECREF(functions);
    Py_DECREF(module);
    return NULL;
  }
  for (i = 0; i < count; ++i) {
    PyObject* f = new_function(&specs[i]);
    if (f == NULL || PyDict_SetItemString(functions, specs[i].name + prefix, f)) {
      Py_XDECREF(f);
      Py_DECREF(module);
      return NULL;
    }
    Py_DECREF(f);
  }
  return module;
}
