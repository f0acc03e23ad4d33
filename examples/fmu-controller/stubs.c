/* The FMI functions the example controller does not implement: FMPy looks every function of
   the standard up when it loads an FMU, so each must exist; these answer fmi2Error / fmi3Error
   (3 in both) and are never called by flatloops. Compiled without the FMI headers, whose
   prototypes they do not match: only their names matter to the loader. */
#define STUB(name) __attribute__((visibility("default"))) int name(void) { return 3; }
#define STUB2(name) STUB(fmi2##name)
#define STUB3(name) STUB(fmi3##name)

#ifdef FMI3
#define STUBS \
    STUB3(ActivateModelPartition) STUB3(CompletedIntegratorStep) STUB3(DeserializeFMUState) \
    STUB3(EnterConfigurationMode) STUB3(EnterContinuousTimeMode) STUB3(EnterEventMode) \
    STUB3(EnterStepMode) STUB3(EvaluateDiscreteStates) STUB3(ExitConfigurationMode) \
    STUB3(FreeFMUState) STUB3(GetAdjointDerivative) STUB3(GetBinary) STUB3(GetClock) \
    STUB3(GetContinuousStateDerivatives) STUB3(GetContinuousStates) STUB3(GetDirectionalDerivative) \
    STUB3(GetEventIndicators) STUB3(GetFMUState) STUB3(GetFloat32) STUB3(GetInt16) STUB3(GetInt32) \
    STUB3(GetInt64) STUB3(GetInt8) STUB3(GetIntervalDecimal) STUB3(GetIntervalFraction) \
    STUB3(GetNominalsOfContinuousStates) STUB3(GetNumberOfContinuousStates) \
    STUB3(GetNumberOfEventIndicators) STUB3(GetNumberOfVariableDependencies) \
    STUB3(GetOutputDerivatives) STUB3(GetShiftDecimal) STUB3(GetShiftFraction) STUB3(GetString) \
    STUB3(GetUInt16) STUB3(GetUInt32) STUB3(GetUInt64) STUB3(GetUInt8) \
    STUB3(GetVariableDependencies) STUB3(InstantiateModelExchange) \
    STUB3(InstantiateScheduledExecution) STUB3(SerializeFMUState) STUB3(SerializedFMUStateSize) \
    STUB3(SetBinary) STUB3(SetClock) STUB3(SetContinuousStates) STUB3(SetFMUState) STUB3(SetFloat32) \
    STUB3(SetInt16) STUB3(SetInt32) STUB3(SetInt64) STUB3(SetInt8) STUB3(SetIntervalDecimal) \
    STUB3(SetIntervalFraction) STUB3(SetShiftDecimal) STUB3(SetShiftFraction) STUB3(SetString) \
    STUB3(SetTime) STUB3(SetUInt16) STUB3(SetUInt32) STUB3(SetUInt64) STUB3(SetUInt8) \
    STUB3(UpdateDiscreteStates)
#else
#define STUBS \
    STUB2(CancelStep) STUB2(DeSerializeFMUstate) STUB2(FreeFMUstate) STUB2(GetBooleanStatus) \
    STUB2(GetDirectionalDerivative) STUB2(GetFMUstate) STUB2(GetInteger) STUB2(GetIntegerStatus) \
    STUB2(GetRealOutputDerivatives) STUB2(GetRealStatus) STUB2(GetStatus) STUB2(GetString) \
    STUB2(GetStringStatus) STUB2(SerializeFMUstate) STUB2(SerializedFMUstateSize) STUB2(SetFMUstate) \
    STUB2(SetInteger) STUB2(SetRealInputDerivatives) STUB2(SetString)
#endif

STUBS
