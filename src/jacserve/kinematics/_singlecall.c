/* jacserve.kinematics._singlecall: the single Jacobian call's hot path without a Python frame.
 *
 * One type, Calls, the base of kinematics.single.SingleCalls (a Python subclass, one per robot; see
 * that module): Pinocchio's computeFrameJacobian, the robot's pin.Model, n, the result type and
 * each thread's remembered request. Its two methods take the request positionally:
 *
 *   calls.matrix(q, frame, form, expressed_in, rows): computeFrameJacobian(model, data, q, fid,
 *       LOCAL_WORLD_ALIGNED), the conventional [v; w] Jacobian of {n}'s origin in {0}, as it is;
 *   calls.jacobian(q, frame, form, expressed_in, rows): the same on a copy of q, returned as a
 *       JacobianResult whose instance dict is the plan's labels with "matrix" and "q" filled in
 *       (single.labelled_result; the labels' "warnings" is the request's recipe, read later).
 *
 * for this thread's last *direct* request (the same frame, form, expressed_in and rows objects as
 * the call that the Python path handed over through `remember`) and a q that is a float64 ndarray of
 * n finite values. Every other call (another request, q of another type, shape or byte order, a
 * non-finite value, another number of arguments, keywords) goes to the subclass's Python path,
 * `self._jacobian(...)` / `self._matrix(...)`, with its arguments unchanged, which checks them and
 * answers or raises as it always does. The numbers are Pinocchio's either way: the fast path only
 * skips the interpreter's work around the same call.
 *
 * Each thread keeps its own entry (request, Pinocchio frame id, its own pin.Data, labels) in a small
 * table keyed by the thread's identifier: a Data is scratch space written by every call, so two
 * threads never share one. An identifier is reused only after its thread has ended, and then no
 * other thread holds that Data. A thread's entry is never taken by another: once every slot is some
 * thread's, a new thread takes the Python path until prune() frees the slots of ended threads.
 * Nothing here refers back to the robot: a robot is freed as soon as its last reference goes.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

/* The interface single.py expects (Calls, Method and their arguments): a module built from an older
 * source says another number, and the library then takes the Python path instead. */
#define SINGLECALL_API 3

#define SLOTS 16    /* threads with an entry at once: a thread beyond them takes the Python path */
#define NARGS 5 /* q, frame, form, expressed_in, rows */

/* ------------------------------------------------------------------------------------- Calls */

typedef struct {
    unsigned long ident; /* PyThread_get_thread_ident() of the thread that remembered it */
    PyObject *entry;     /* (frame, form, expressed_in, rows, fid, data, labels), or NULL */
} Slot;

typedef struct {
    PyObject_HEAD
    PyObject *compute;     /* pinocchio.computeFrameJacobian; NULL until bind() */
    PyObject *model;       /* the robot's pin.Model */
    PyObject *reference;   /* pinocchio.LOCAL_WORLD_ALIGNED */
    PyObject *result_type; /* JacobianResult */
    Py_ssize_t n;          /* joints: the length of q */
    Slot slots[SLOTS];
} Calls;

static PyTypeObject CallsType;
static PyObject *str_matrix, *str_q, *str_python_jacobian, *str_python_matrix, *empty_tuple;
static PyArray_Descr *float64_descr; /* np.dtype(np.float64): a checked q's dtype is this object */

static PyObject *
calls_remember(Calls *self, PyObject *args)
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
calls_prune(Calls *self, PyObject *live)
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
calls_forget(Calls *self, PyObject *Py_UNUSED(ignored))
{
    for (int s = 0; s < SLOTS; s++) Py_CLEAR(self->slots[s].entry);
    Py_RETURN_NONE;
}

static PyObject *
calls_remembered(Calls *self, PyObject *Py_UNUSED(ignored))
{
    const unsigned long ident = PyThread_get_thread_ident();
    for (int s = 0; s < SLOTS; s++) {
        if (self->slots[s].entry != NULL && self->slots[s].ident == ident) return Py_NewRef(self->slots[s].entry);
    }
    Py_RETURN_NONE;
}

static int
calls_traverse(Calls *self, visitproc visit, void *arg)
{
    Py_VISIT(self->compute);
    Py_VISIT(self->model);
    Py_VISIT(self->reference);
    Py_VISIT(self->result_type);
    for (int s = 0; s < SLOTS; s++) Py_VISIT(self->slots[s].entry);
    return 0;
}

static int
calls_clear(Calls *self)
{
    Py_CLEAR(self->compute);
    Py_CLEAR(self->model);
    Py_CLEAR(self->reference);
    Py_CLEAR(self->result_type);
    for (int s = 0; s < SLOTS; s++) Py_CLEAR(self->slots[s].entry);
    return 0;
}

static void
calls_dealloc(Calls *self)
{
    PyObject_GC_UnTrack(self);
    calls_clear(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *
calls_new(PyTypeObject *type, PyObject *Py_UNUSED(args), PyObject *Py_UNUSED(kwds))
{
    return type->tp_alloc(type, 0); /* the subclass's __init__ takes the arguments, then bind()s */
}

/* The result type: built by object.__new__ and given an instance dict (labelled()). */
static int
plain_result_type(PyObject *result_type)
{
    if (!PyType_Check(result_type)) return 0;
    PyTypeObject *t = (PyTypeObject *)result_type;
    int has_dict = t->tp_dictoffset != 0;
#ifdef Py_TPFLAGS_MANAGED_DICT
    has_dict = has_dict || PyType_HasFeature(t, Py_TPFLAGS_MANAGED_DICT);
#endif
    return t->tp_new == PyBaseObject_Type.tp_new && has_dict;
}

static PyObject *
calls_bind(Calls *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"compute", "model", "reference", "result_type", "n", NULL};
    PyObject *compute, *model, *reference, *result_type;
    Py_ssize_t n;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOOn:bind", kwlist, &compute, &model, &reference,
                                     &result_type, &n)) {
        return NULL;
    }
    if (!plain_result_type(result_type)) {
        PyErr_SetString(PyExc_TypeError,
                        "bind: result_type must be a class that object.__new__ builds, with an instance dict");
        return NULL;
    }
    Py_XSETREF(self->compute, Py_NewRef(compute));
    Py_XSETREF(self->model, Py_NewRef(model));
    Py_XSETREF(self->reference, Py_NewRef(reference));
    Py_XSETREF(self->result_type, Py_NewRef(result_type));
    self->n = n;
    for (int s = 0; s < SLOTS; s++) Py_CLEAR(self->slots[s].entry); /* requests of the old model */
    Py_RETURN_NONE;
}

/* --------------------------------------------------------------------------------- fast path */

/* q as the Python path accepts it unchecked: exactly an ndarray of dtype float64 (native order),
 * shape (n,), every value finite. Anything else is for the Python path to check. */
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

/* This thread's entry for the request args[1..4] (frame, form, expressed_in, rows), borrowed, or
 * NULL: another request, or none remembered. */
static PyObject *
recalled(Calls *calls, PyObject *const *args)
{
    const unsigned long ident = PyThread_get_thread_ident();
    for (int s = 0; s < SLOTS; s++) {
        PyObject *entry = calls->slots[s].entry;
        if (entry != NULL && calls->slots[s].ident == ident) {
            for (int i = 0; i < 4; i++) {
                if (PyTuple_GET_ITEM(entry, i) != args[i + 1]) return NULL;
            }
            return entry;
        }
    }
    return NULL;
}

/* The labelled result: a copy of q, Pinocchio's matrix at it, and a result built as
 * single.labelled_result builds it: object.__new__(result_type), its instance dict updated with
 * the labels (the fields in order, matrix and q None), then matrix and q filled in. */
static PyObject *
labelled(Calls *calls, PyObject *entry, PyArrayObject *q)
{
    npy_intp length = calls->n;
    PyObject *q_copy = PyArray_SimpleNew(1, &length, NPY_DOUBLE);
    if (q_copy == NULL) return NULL;
    const char *from = PyArray_BYTES(q);
    const npy_intp stride = PyArray_STRIDE(q, 0);
    double *to = (double *)PyArray_DATA((PyArrayObject *)q_copy);
    for (Py_ssize_t i = 0; i < calls->n; i++) memcpy(to + i, from + i * stride, sizeof(double));

    PyObject *argv[5] = {calls->model, PyTuple_GET_ITEM(entry, 5), q_copy, PyTuple_GET_ITEM(entry, 4),
                         calls->reference};
    PyObject *matrix = PyObject_Vectorcall(calls->compute, argv, 5, NULL);
    PyObject *values = NULL, *result = NULL;
    if (matrix == NULL) goto done;
    /* The instance's own dict, filled in place as labelled_result does (not a new dict set with
     * PyObject_GenericSetDict: CPython 3.13.0 then still reads the object's inline values). */
    result = PyBaseObject_Type.tp_new((PyTypeObject *)calls->result_type, empty_tuple, NULL);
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

/* The Python path: self.<name>(*args), the arguments unchanged. */
static PyObject *
python_path(Calls *self, PyObject *name, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames)
{
    PyObject *argv[1 + NARGS + 8];
    const Py_ssize_t nkw = kwnames == NULL ? 0 : PyTuple_GET_SIZE(kwnames);
    if (nargs + nkw > NARGS + 8) { /* more than the Python path takes: its TypeError, by the slow way */
        PyObject *method = PyObject_GetAttr((PyObject *)self, name);
        if (method == NULL) return NULL;
        PyObject *result = PyObject_Vectorcall(method, args, nargs, kwnames);
        Py_DECREF(method);
        return result;
    }
    argv[0] = (PyObject *)self;
    for (Py_ssize_t i = 0; i < nargs + nkw; i++) argv[i + 1] = args[i];
    return PyObject_VectorcallMethod(name, argv, 1 + nargs, kwnames);
}

/* calls.jacobian / calls.matrix: the compiled path, or the Python path (see the top of the file). */
static PyObject *
single_call(Calls *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames, int labelled_call)
{
    PyObject *name = labelled_call ? str_python_jacobian : str_python_matrix;
    if (nargs != NARGS || kwnames != NULL || self->compute == NULL) {
        return python_path(self, name, args, nargs, kwnames);
    }
    PyObject *entry = recalled(self, args);
    if (entry == NULL || !q_is_checked(args[0], self->n)) return python_path(self, name, args, nargs, NULL);
    /* The entry kept alive while Pinocchio runs: a remember() from another thread may replace it
     * if the interpreter switches threads. (The caller holds self.) */
    Py_INCREF(entry);
    PyObject *result;
    if (labelled_call) {
        result = labelled(self, entry, (PyArrayObject *)args[0]);
    }
    else { /* Pinocchio's matrix as it is */
        PyObject *argv[5] = {self->model, PyTuple_GET_ITEM(entry, 5), args[0], PyTuple_GET_ITEM(entry, 4),
                             self->reference};
        result = PyObject_Vectorcall(self->compute, argv, 5, NULL);
    }
    Py_DECREF(entry);
    return result;
}

static PyObject *
calls_jacobian(Calls *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames)
{
    return single_call(self, args, nargs, kwnames, 1);
}

static PyObject *
calls_matrix(Calls *self, PyObject *const *args, Py_ssize_t nargs, PyObject *kwnames)
{
    return single_call(self, args, nargs, kwnames, 0);
}

static PyMethodDef calls_methods[] = {
    {"jacobian", (PyCFunction)(void (*)(void))calls_jacobian, METH_FASTCALL | METH_KEYWORDS,
     "jacobian(q, frame, form, expressed_in, rows) -> JacobianResult (the compiled path, or self._jacobian)."},
    {"matrix", (PyCFunction)(void (*)(void))calls_matrix, METH_FASTCALL | METH_KEYWORDS,
     "matrix(q, frame, form, expressed_in, rows) -> the bare matrix (the compiled path, or self._matrix)."},
    {"bind", (PyCFunction)(void (*)(void))calls_bind, METH_VARARGS | METH_KEYWORDS,
     "bind(compute, model, reference, result_type, n): what the compiled path calls (forgets every request)."},
    {"remember", (PyCFunction)calls_remember, METH_VARARGS,
     "remember(frame, form, expressed_in, rows, fid, data, labels) -> bool: this thread's direct request "
     "(False: every slot is another thread's)."},
    {"prune", (PyCFunction)calls_prune, METH_O, "prune(live): drop the entries of threads not in the set live."},
    {"remembered", (PyCFunction)calls_remembered, METH_NOARGS, "this thread's entry, or None."},
    {"forget", (PyCFunction)calls_forget, METH_NOARGS, "forget every thread's request."},
    {NULL},
};

static PyTypeObject CallsType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "jacserve.kinematics._singlecall.Calls",
    .tp_basicsize = sizeof(Calls),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_BASETYPE,
    .tp_doc = "A robot's single Jacobian calls with their hot path in C (the base of kinematics.single.SingleCalls).",
    .tp_new = calls_new,
    .tp_dealloc = (destructor)calls_dealloc,
    .tp_traverse = (traverseproc)calls_traverse,
    .tp_clear = (inquiry)calls_clear,
    .tp_methods = calls_methods,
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
    str_matrix = PyUnicode_InternFromString("matrix");
    str_q = PyUnicode_InternFromString("q");
    str_python_jacobian = PyUnicode_InternFromString("_jacobian");
    str_python_matrix = PyUnicode_InternFromString("_matrix");
    empty_tuple = PyTuple_New(0);
    float64_descr = PyArray_DescrFromType(NPY_DOUBLE);
    if (str_matrix == NULL || str_q == NULL || str_python_jacobian == NULL || str_python_matrix == NULL
        || empty_tuple == NULL || float64_descr == NULL) {
        return NULL;
    }
    if (PyType_Ready(&CallsType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) return NULL;
    if (PyModule_AddObjectRef(m, "Calls", (PyObject *)&CallsType) < 0
        || PyModule_AddIntConstant(m, "API", SINGLECALL_API) < 0
        || PyModule_AddIntConstant(m, "SLOTS", SLOTS) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
