"""Names vulture cannot see used: protocols of Python, numba and MuJoCo (read by vulture only).

Each line names something used from outside the code vulture reads; anything else it reports is
dead code to remove (``tests/test_dead_code.py``).
"""

_: object = None

_ = (
    _.__getattr__,  # module protocol: delta_arc's lazy public names
    _.__dir__,  # module protocol: dir(delta_arc) lists them
    _.mtime_ns,  # _jit._file_digest: part of the functools.cache key, so an edited file is re-read
    _.get_source_stamp,  # numba's cache locator interface, overridden in _jit
    _._compile_child,  # _jit: the precompile child runs it by name (python -c "from ... import")
    _.pytest_configure,  # pytest's hook in tests/conftest.py
    _.pytest_xdist_node_collection_finished,  # pytest-xdist's hook in tests/conftest.py
    _.pytest_collection_modifyitems,  # pytest's hook in tests/conftest.py
    _.start_http_server,  # Dask's Scheduler/Worker hook, overridden (studies/_dask_local.py)
    _.linkage,  # llvmlite GlobalVariable attribute, set for the callback's slot (sim/callback.py)
    _._py_file,  # numba's UserProvidedCacheLocator reads these attributes
    _._lineno,
    _._cache_path,
    _._numba_type_,  # numba's typeof reads it (delta_arc._native.NativeKernel)
    _._NativeKernelModel,  # _native: registered with numba by their decorators (the data
    _._unbox_native,  # model and the unboxing of a NativeKernel argument)
    _.typingctx,  # numba @intrinsic: (typingctx, *args) and codegen(context, builder, sig, args)
    _.signature,
    _.model_address,  # the intrinsic's arguments: typed by the signature, not read in Python
    _.data_address,
    _.offsamples,  # MuJoCo model.vis.quality field, set for the fast render quality
    _.fixedcamid,  # MuJoCo MjvCamera field, set to look through a scene camera
    _.distance,  # MjvCamera fields, set to aim the free camera (delta-arc interact)
    _.azimuth,
    _.elevation,
    _.no_callback_left,  # an autouse pytest fixture (tests/sim/test_callback.py)
    _.varpi,  # a field of the Theorem 1 result (analysis.UltimateBound), read by users
    _.ParametersNotADataclass,  # tests/test_docs_facts.py names it in a string (module:Class)
    # Layout tables that document the compiled plant's offsets beside the F_/I_ constants.
    _.ARRAY_FIELDS,
    _.FLOAT_FIELDS,
    # Added with issue 19 (robot and plant protocol, merged while its follow-ups are open): the
    # plant protocol's end-effector and per-step closure readings, the rigid-chain solve of the
    # acceleration check and the tuned-model writer; each to be used or removed there.
    _.end_effector_pos,
    _.last_loop_closure_error,
    _.rigid_acceleration,
    _.write_tuned,
)
