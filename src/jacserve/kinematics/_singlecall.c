/* jacserve.kinematics._singlecall: the single Jacobian call's hot path without a Python frame.
 *
 * Two types (see kinematics/single.py for how the robot uses them):
 *
 *   Method  stands, on the Robot class, for `jacobian` or `jacobian_matrix` (the Python methods'
 *           functions, kept as `function`). A method descriptor, like a Python function: it binds
 *           to a robot, and `robot.jacobian(q)` calls it with the robot first, without a bound
 *           object.
 *   State   one per robot, in its instance dict under the key the Method knows: Pinocchio's
 *           computeFrameJacobian, the robot's pin.Model, n, and each thread's remembered request.
 *
 * Called with this thread's last *direct* request (the same frame, form, expressed_in and rows
 * objects as the call that the Python method handed over through `State.remember`) and a q that is
 * a float64 ndarray of n finite values, a Method does in C what the Python method's hot path does:
 *
 *   jacobian_matrix: computeFrameJacobian(model, data, q, fid, LOCAL_WORLD_ALIGNED), the conventional
 *                    [v; w] Jacobian of {n}'s origin in {0}, Pinocchio's matrix as it is;
 *   jacobian:        the same on a copy of q, returned as a JacobianResult whose instance dict is
 *                    the plan's labels with "matrix" and "q" filled in (single.labelled_result).
 *
 * Every other call (another request, q of another type, shape or byte order, a non-finite value, a
 * keyword the fast path does not know, a robot without a State) goes to the Python function with
 * its arguments unchanged, which checks them and answers or raises as it always does. The numbers
 * are Pinocchio's either way: the fast path only skips the interpreter's work around the same call.
 *
 * Each thread keeps its own entry (request, Pinocchio frame id, its own pin.Data, labels) in a small
 * table keyed by the thread's identifier: a Data is scratch space written by every call, so two
 * threads never share one. An identifier is reused only after its thread has ended, and then no
 * other thread holds that Data. A thread's entry is never taken by another: once every slot is some
 * thread's, a new thread takes the Python path until prune() frees the slots of ended threads.
 * Neither type refers back to the robot: a robot is freed as soon as its last reference goes.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

/* The interface single.py expects (State, Method and their arguments): a module built from an older
 * source says another number, and the library then takes the Python path instead. */
#define SINGLECALL_API 2

#define SLOTS 16    /* threads with an entry at once: a thread beyond them takes the Python path */
#define MAX_ARGS 7  /* q, frame, form, expressed_in, rows[, point, orientation] */

/* ------------------------------------------------------------------------------------- State */

typedef struct {
    unsigned long ident; /* PyThread_get_thread_ident() of the thread that remembered it */
    PyObject *entry;     /* (frame, form, expressed_in, rows, fid, data, labels), or NULL */
} Slot;

typedef struct {
    PyObject_HEAD
    PyObject *compute;      /* pinocchio.computeFrameJacobian */
    PyObject *model;        /* the robot's pin.Model */
    PyObject *reference;    /* pinocchio.LOCAL_WORLD_ALIGNED */
    PyObject *form_default; /* the methods' default form (Form.CONVENTIONAL) */
    Py_ssize_t n;           /* joints: the length of q */
    Slot slots[SLOTS];
} State;

static PyTypeObject StateType;

static PyObject *
state_remember(State *self, PyObject *args)
{
    PyObject *frame, *form, *expressed_in, *rows, *fid, *data, *labels;
    if (!PyArg_ParseTuple(args, "OOOOO!OO!:remember", &frame, &form, &expressed_in, &rows, &PyLong_Type, &fid,
                          &data, &PyDict_Type, &labels)) {
        return NULL;
    }
    PyObject *entry = PyTuple_Pack(7, frame, form, expressed_in, rows, fid, data, labels);
    if (entry == NULL) return NULL;
    const unsigned long ident = PyThread_get_thread_ident();
    int slot = -1;
    for (int s = 0; s < SLOTS && slot < 0; s++) {
        if (self->slots[s].entry != NULL && self->slots[s].ident == ident) slot = s;
    }
    for (int s = 0; s < SLOTS && slot < 0; s++) {
        if (self->slots[s].entry == NULL) slot = s;
    }
    if (slot < 0) { /* every slot is another thread's: never evicted, so that none of them loses its
                     * fast path for good (its Python method still recalls the request: it would not
                     * hand it over again); prune() frees the slots of threads that have ended */
        Py_DECREF(entry);
        Py_RETURN_FALSE;
    }
    PyObject *old = self->slots[slot].entry;
    self->slots[slot].ident = ident;
    self->slots[slot].entry = entry;
    Py_XDECREF(old);
    Py_RETURN_TRUE;
}

/* prune(live): drop the entries of threads whose identifiers are not in the set `live`. */
static PyObject *
state_prune(State *self, PyObject *live)
{
    if (!PyAnySet_Check(live)) {
        PyErr_SetString(PyExc_TypeError, "prune: live must be a set of thread identifiers");
        return NULL;
    }
    for (int s = 0; s < SLOTS; s++) {
        if (self->slots[s].entry == NULL) continue;
        PyObject *ident = PyLong_FromUnsignedLong(self->slots[s].ident);
        if (ident == NULL) return NULL;
        const int alive = PySet_Contains(live, ident);
        Py_DECREF(ident);
        if (alive < 0) return NULL;
        if (!alive) Py_CLEAR(self->slots[s].entry);
    }
    Py_RETURN_NONE;
}

static PyObject *
state_forget(State *self, PyObject *Py_UNUSED(ignored))
{
    for (int s = 0; s < SLOTS; s++) Py_CLEAR(self->slots[s].entry);
    Py_RETURN_NONE;
}

static PyObject *
state_remembered(State *self, PyObject *Py_UNUSED(ignored))
{
    const unsigned long ident = PyThread_get_thread_ident();
    for (int s = 0; s < SLOTS; s++) {
        if (self->slots[s].entry != NULL && self->slots[s].ident == ident) return Py_NewRef(self->slots[s].entry);
    }
    Py_RETURN_NONE;
}

static int
state_traverse(State *self, visitproc visit, void *arg)
{
    Py_VISIT(self->compute);
    Py_VISIT(self->model);
    Py_VISIT(self->reference);
    Py_VISIT(self->form_default);
    for (int s = 0; s < SLOTS; s++) Py_VISIT(self->slots[s].entry);
    return 0;
}

static int
state_clear(State *self)
{
    Py_CLEAR(self->compute);
    Py_CLEAR(self->model);
    Py_CLEAR(self->reference);
    Py_CLEAR(self->form_default);
    for (int s = 0; s < SLOTS; s++) Py_CLEAR(self->slots[s].entry);
    return 0;
}

static void
state_dealloc(State *self)
{
    PyObject_GC_UnTrack(self);
    state_clear(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *
state_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"compute", "model", "reference", "form_default", "n", NULL};
    PyObject *compute, *model, *reference, *form_default;
    Py_ssize_t n;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOn:State", kwlist, &compute, &model, &reference,
                                     &form_default, &n)) {
        return NULL;
    }
    State *self = (State *)type->tp_alloc(type, 0);
    if (self == NULL) return NULL;
    self->compute = Py_NewRef(compute);
    self->model = Py_NewRef(model);
    self->reference = Py_NewRef(reference);
    self->form_default = Py_NewRef(form_default);
    self->n = n;
    return (PyObject *)self;
}

static PyMethodDef state_methods[] = {
    {"remember", (PyCFunction)state_remember, METH_VARARGS,
     "remember(frame, form, expressed_in, rows, fid, data, labels) -> bool: this thread's direct request "
     "(False: every slot is another thread's)."},
    {"prune", (PyCFunction)state_prune, METH_O, "prune(live): drop the entries of threads not in the set live."},
    {"remembered", (PyCFunction)state_remembered, METH_NOARGS, "this thread's entry, or None."},
    {"forget", (PyCFunction)state_forget, METH_NOARGS, "forget every thread's request."},
    {NULL},
};

static PyTypeObject StateType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "jacserve.kinematics._singlecall.State",
    .tp_basicsize = sizeof(State),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_doc = "A robot's single-call state: Pinocchio's model and each thread's remembered request.",
    .tp_new = state_new,
    .tp_dealloc = (destructor)state_dealloc,
    .tp_traverse = (traverseproc)state_traverse,
    .tp_clear = (inquiry)state_clear,
    .tp_methods = state_methods,
};

/* ------------------------------------------------------------------------------------ Method */

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    PyObject *function;    /* the Python method's function: every call the fast path does not take */
    PyObject *state_key;   /* the key of the robot's State in its instance dict */
    PyObject *result_type; /* JacobianResult for `jacobian`; NULL for `jacobian_matrix` */
    int nparams;           /* after the robot: 5 (jacobian_matrix) or 7 (jacobian: point, orientation) */
} Method;

static PyObject *param_names[MAX_ARGS]; /* interned: q, frame, form, expressed_in, rows, point, orientation */
static PyObject *str_matrix, *str_q, *empty_tuple;
static PyArray_Descr *float64_descr; /* np.dtype(np.float64): a checked q's dtype is this object */

static int
param_index(PyObject *name, int nparams)
{
    for (int i = 0; i < nparams; i++) {
        if (name == param_names[i]) return i; /* keywords in source are interned */
    }
    for (int i = 0; i < nparams; i++) {
        if (PyUnicode_Check(name) && PyUnicode_Compare(name, param_names[i]) == 0) return i;
    }
    return -1;
}

/* q as the Python hot path accepts it unchecked: exactly an ndarray of dtype float64 (native
 * order), shape (n,), every value finite. Anything else is for the Python function to check. */
static int
q_is_checked(PyObject *q, Py_ssize_t n)
{
    if (!PyArray_CheckExact(q)) return 0;
    PyArrayObject *a = (PyArrayObject *)q;
    if (PyArray_DESCR(a) != float64_descr || PyArray_NDIM(a) != 1 || PyArray_DIM(a, 0) != n) return 0;
    const char *p = PyArray_BYTES(a);
    const npy_intp stride = PyArray_STRIDE(a, 0);
    for (Py_ssize_t i = 0; i < n; i++, p += stride) {
        double x;
        memcpy(&x, p, sizeof x); /* q need not be aligned */
        if (!isfinite(x)) return 0;
    }
    return 1;
}

/* The robot's State (a new reference), or NULL (no error set) when it has none. Looked up as an
 * attribute, not through the instance dict: asking for the dict would make CPython give up the
 * robot's inline attribute values, which slows every other attribute access on it (3.11, 3.12). */
static State *
robot_state(Method *self, PyObject *robot)
{
    PyObject *state = PyObject_GetAttr(robot, self->state_key);
    if (state == NULL) {
        PyErr_Clear(); /* no State: the Python function says what is wrong, if anything */
        return NULL;
    }
    if (!Py_IS_TYPE(state, &StateType)) {
        Py_DECREF(state);
        return NULL;
    }
    return (State *)state;
}

/* This thread's entry for the request (frame, form, expressed_in, rows), borrowed, or NULL. */
static PyObject *
recalled(State *state, PyObject *frame, PyObject *form, PyObject *expressed_in, PyObject *rows)
{
    const unsigned long ident = PyThread_get_thread_ident();
    for (int s = 0; s < SLOTS; s++) {
        PyObject *entry = state->slots[s].entry;
        if (entry != NULL && state->slots[s].ident == ident) {
            if (PyTuple_GET_ITEM(entry, 0) != frame || PyTuple_GET_ITEM(entry, 1) != form
                || PyTuple_GET_ITEM(entry, 2) != expressed_in || PyTuple_GET_ITEM(entry, 3) != rows) {
                return NULL;
            }
            return entry;
        }
    }
    return NULL;
}

/* The labelled result: a copy of q, Pinocchio's matrix at it, and a JacobianResult built as
 * single.labelled_result builds it: object.__new__(JacobianResult), its instance dict updated with
 * the labels (the fields in order, matrix and q None), then matrix and q filled in. */
static PyObject *
labelled(Method *self, State *state, PyObject *entry, PyArrayObject *q)
{
    npy_intp length = state->n;
    PyObject *q_copy = PyArray_SimpleNew(1, &length, NPY_DOUBLE);
    if (q_copy == NULL) return NULL;
    const char *from = PyArray_BYTES(q);
    const npy_intp stride = PyArray_STRIDE(q, 0);
    double *to = (double *)PyArray_DATA((PyArrayObject *)q_copy);
    for (Py_ssize_t i = 0; i < state->n; i++) memcpy(to + i, from + i * stride, sizeof(double));

    PyObject *argv[5] = {state->model, PyTuple_GET_ITEM(entry, 5), q_copy, PyTuple_GET_ITEM(entry, 4),
                         state->reference};
    PyObject *matrix = PyObject_Vectorcall(state->compute, argv, 5, NULL);
    PyObject *values = NULL, *result = NULL;
    if (matrix == NULL) goto done;
    /* The instance's own dict, filled in place as labelled_result does (not a new dict set with
     * PyObject_GenericSetDict: CPython 3.13.0 then still reads the object's inline values). */
    result = PyBaseObject_Type.tp_new((PyTypeObject *)self->result_type, empty_tuple, NULL);
    if (result == NULL) goto done;
    values = PyObject_GenericGetDict(result, NULL);
    if (values == NULL || PyDict_Update(values, PyTuple_GET_ITEM(entry, 6)) < 0
        || PyDict_SetItem(values, str_matrix, matrix) < 0 || PyDict_SetItem(values, str_q, q_copy) < 0) {
        Py_CLEAR(result);
    }
done:
    Py_XDECREF(values);
    Py_XDECREF(matrix);
    Py_DECREF(q_copy);
    return result;
}

/* method(robot, q, frame=None, form=CONVENTIONAL, expressed_in=None, rows=None[, point, orientation]) */
static PyObject *
method_vectorcall(PyObject *callable, PyObject *const *args, size_t nargsf, PyObject *kwnames)
{
    Method *self = (Method *)callable;
    const Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    PyObject *a[MAX_ARGS] = {NULL}; /* the arguments after the robot, NULL where not given */
    State *state = NULL;
    if (nargs < 1 || nargs > 1 + self->nparams) goto slow;
    for (Py_ssize_t i = 1; i < nargs; i++) a[i - 1] = args[i];
    if (kwnames != NULL) {
        const Py_ssize_t nkw = PyTuple_GET_SIZE(kwnames);
        for (Py_ssize_t k = 0; k < nkw; k++) {
            const int i = param_index(PyTuple_GET_ITEM(kwnames, k), self->nparams);
            if (i < 0 || a[i] != NULL) goto slow; /* unknown, or given twice: the Python error */
            a[i] = args[nargs + k];
        }
    }
    if (a[0] == NULL) goto slow; /* no q */
    for (int i = 5; i < self->nparams; i++) { /* point, orientation: only None takes a plan */
        if (a[i] != NULL && a[i] != Py_None) goto slow;
    }
    state = robot_state(self, args[0]);
    if (state == NULL) goto slow;
    PyObject *entry = recalled(state, a[1] ? a[1] : Py_None, a[2] ? a[2] : state->form_default,
                               a[3] ? a[3] : Py_None, a[4] ? a[4] : Py_None);
    if (entry == NULL || !q_is_checked(a[0], state->n)) {
        Py_DECREF(state);
        goto slow;
    }

    /* The entry kept alive while Pinocchio runs (as the State is, by our reference): a remember()
     * from another thread may replace it, or the robot lose its State, if the interpreter switches. */
    Py_INCREF(entry);
    PyObject *result;
    if (self->result_type == NULL) { /* jacobian_matrix: Pinocchio's matrix as it is */
        PyObject *argv[5] = {state->model, PyTuple_GET_ITEM(entry, 5), a[0], PyTuple_GET_ITEM(entry, 4),
                             state->reference};
        result = PyObject_Vectorcall(state->compute, argv, 5, NULL);
    }
    else {
        result = labelled(self, state, entry, (PyArrayObject *)a[0]);
    }
    Py_DECREF(state);
    Py_DECREF(entry);
    return result;
slow:
    return PyObject_Vectorcall(self->function, args, nargsf, kwnames);
}

static PyObject *
method_descr_get(PyObject *self, PyObject *obj, PyObject *Py_UNUSED(type))
{
    if (obj == NULL || obj == Py_None) return Py_NewRef(self); /* Robot.jacobian: the method itself */
    return PyMethod_New(self, obj);                           /* robot.jacobian: bound, like a function */
}

static int
method_traverse(Method *self, visitproc visit, void *arg)
{
    Py_VISIT(self->function);
    Py_VISIT(self->state_key);
    Py_VISIT(self->result_type);
    return 0;
}

static int
method_clear(Method *self)
{
    Py_CLEAR(self->function);
    Py_CLEAR(self->state_key);
    Py_CLEAR(self->result_type);
    return 0;
}

static void
method_dealloc(Method *self)
{
    PyObject_GC_UnTrack(self);
    method_clear(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *
method_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"function", "state_key", "result_type", NULL};
    PyObject *function, *state_key, *result_type = Py_None;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OU|O:Method", kwlist, &function, &state_key, &result_type)) {
        return NULL;
    }
    if (result_type != Py_None) {
        /* built by object.__new__ and given an instance dict (labelled()): a plain Python class */
        PyTypeObject *t = (PyTypeObject *)result_type;
        int has_dict = PyType_Check(result_type) && t->tp_dictoffset != 0;
#ifdef Py_TPFLAGS_MANAGED_DICT
        has_dict = has_dict || (PyType_Check(result_type) && PyType_HasFeature(t, Py_TPFLAGS_MANAGED_DICT));
#endif
        if (!PyType_Check(result_type) || t->tp_new != PyBaseObject_Type.tp_new || !has_dict) {
            PyErr_SetString(PyExc_TypeError,
                            "Method: result_type must be a class that object.__new__ builds, with an instance dict");
            return NULL;
        }
    }
    Method *self = (Method *)type->tp_alloc(type, 0);
    if (self == NULL) return NULL;
    self->vectorcall = method_vectorcall;
    self->function = Py_NewRef(function);
    Py_INCREF(state_key);
    PyUnicode_InternInPlace(&state_key);
    self->state_key = state_key;
    self->result_type = result_type == Py_None ? NULL : Py_NewRef(result_type);
    self->nparams = result_type == Py_None ? 5 : 7; /* labelled: jacobian's point and orientation too */
    return (PyObject *)self;
}

static PyObject *
method_get_attr_of_function(Method *self, void *closure)
{
    return PyObject_GetAttrString(self->function, (const char *)closure);
}

static PyObject *
method_get_wrapped(Method *self, void *Py_UNUSED(closure))
{
    return Py_NewRef(self->function);
}

/* Pickled by reference, as a function is: its module and qualified name. */
static PyObject *
method_reduce(Method *self, PyObject *Py_UNUSED(ignored))
{
    return PyObject_GetAttrString(self->function, "__qualname__");
}

static PyMethodDef method_methods[] = {
    {"__reduce__", (PyCFunction)method_reduce, METH_NOARGS, "pickled by reference, as the function is"},
    {NULL},
};

static PyObject *
method_repr(Method *self)
{
    return PyUnicode_FromFormat("<compiled %R>", self->function);
}

static PyGetSetDef method_getset[] = {
    {"__doc__", (getter)method_get_attr_of_function, NULL, "the Python method's docstring", "__doc__"},
    {"__name__", (getter)method_get_attr_of_function, NULL, "the Python method's name", "__name__"},
    {"__qualname__", (getter)method_get_attr_of_function, NULL, "the Python method's qualified name",
     "__qualname__"},
    {"__module__", (getter)method_get_attr_of_function, NULL, "the Python method's module", "__module__"},
    {"__annotations__", (getter)method_get_attr_of_function, NULL, "the Python method's annotations",
     "__annotations__"},
    {"__defaults__", (getter)method_get_attr_of_function, NULL, "the Python method's defaults", "__defaults__"},
    {"__kwdefaults__", (getter)method_get_attr_of_function, NULL, "the Python method's keyword defaults",
     "__kwdefaults__"},
    {"__wrapped__", (getter)method_get_wrapped, NULL, "the Python method's function (every call off the fast path)",
     NULL},
    {NULL},
};

static PyTypeObject MethodType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "jacserve.kinematics._singlecall.Method",
    .tp_basicsize = sizeof(Method),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_HAVE_VECTORCALL
                | Py_TPFLAGS_METHOD_DESCRIPTOR,
    .tp_doc = "A Robot's single-call Jacobian method with its hot path in C (see the module).",
    .tp_new = method_new,
    .tp_dealloc = (destructor)method_dealloc,
    .tp_traverse = (traverseproc)method_traverse,
    .tp_clear = (inquiry)method_clear,
    .tp_repr = (reprfunc)method_repr,
    .tp_call = PyVectorcall_Call,
    .tp_vectorcall_offset = offsetof(Method, vectorcall),
    .tp_descr_get = method_descr_get,
    .tp_getset = method_getset,
    .tp_methods = method_methods,
};

/* ------------------------------------------------------------------------------------ module */

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "jacserve.kinematics._singlecall",
    .m_doc = "The single Jacobian call's hot path in C (see jacserve.kinematics.single).",
    .m_size = -1,
};

PyMODINIT_FUNC
PyInit__singlecall(void)
{
    import_array();
    static const char *names[MAX_ARGS] = {"q", "frame", "form", "expressed_in", "rows", "point", "orientation"};
    for (int i = 0; i < MAX_ARGS; i++) {
        param_names[i] = PyUnicode_InternFromString(names[i]);
        if (param_names[i] == NULL) return NULL;
    }
    str_matrix = PyUnicode_InternFromString("matrix");
    str_q = PyUnicode_InternFromString("q");
    empty_tuple = PyTuple_New(0);
    float64_descr = PyArray_DescrFromType(NPY_DOUBLE);
    if (str_matrix == NULL || str_q == NULL || empty_tuple == NULL || float64_descr == NULL) return NULL;
    if (PyType_Ready(&StateType) < 0 || PyType_Ready(&MethodType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    if (PyModule_AddObjectRef(m, "State", (PyObject *)&StateType) < 0
        || PyModule_AddObjectRef(m, "Method", (PyObject *)&MethodType) < 0
        || PyModule_AddIntConstant(m, "API", SINGLECALL_API) < 0
        || PyModule_AddIntConstant(m, "SLOTS", SLOTS) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
