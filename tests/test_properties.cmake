# Included by ctest after the discovered tests (tests/CMakeLists.txt, TEST_INCLUDE_FILES).
#
# COST: ctest -j starts the costliest tests first, so that no long test starts last and runs
# alone; a clean build has no Testing/Temporary/CTestCostData.txt to learn the order from. The
# costs are seconds on the CI machine (docs/BENCHMARKS.md, CI), Release and under the sanitizers.
# LABELS: `slow` for the tests that take 5 s or more in either build, `fast` for the others
# (`ctest -L fast` for the edit-test loop), and the module of the test's program. A name below that no test has any more is ignored.

# name, Release seconds, sanitizer seconds
set(_sabiom_costs
  "FitRoundTrip.Sadness" 35 0
  "FitRoundTrip.Disgust" 27 0
  "Expressions.JoyAgreesAcrossLevels" 24 0
  "Demo.MainJobWritesEverythingAndItsPageLoadsInChromium" 31 58
  "FitRoundTrip.Joy" 16 27
  "Expressions.AgreeWithScannedFacesFromIctFaceKit" 16 0
  "FitCommand.AstronautSmiles" 11 18
  "Expressions.FullSmileMovesTheCornersAsFarAsARealSmile" 10 6
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/orbicularis_oris_upper_R" 7 4
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/levator_labii_superioris_R" 7 5
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/depressor_labii_inferioris_R" 7 5
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/buccinator_R" 7 3
  "FaceEquilibrium.StaticBackwardEulerAndSymplecticEulerRestAgree" 7 3
  "FaceEquilibrium.ExplicitWithLipContactComesToRest" 7 0
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/zygomaticus_minor_R" 6 2
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/orbicularis_oris_lower_R" 6 2
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/mentalis_R" 6 3
  "CompareCommand.WithoutNeutralSaysWhatItCannotMeasure" 6 10
  "RenderTeeth.OpenMouthShowsTheTeeth" 6 0
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/zygomaticus_major_L" 5 2
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/levator_labii_superioris_alaeque_nasi_R" 5 4
  "FaceSkull.NoNodeEntersTheBoneUnderAStrongPressInAnyIntegrator" 5 24
  "ExportCli.GlbRoundTripsAndPassesTheKhronosValidator" 5 15
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/zygomaticus_major_R" 4 3
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/risorius_R" 4 4
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/levator_anguli_oris_R" 4 4
  "Rig/MuscleAlone.MovesItsInsertionTheAnatomicalWay/depressor_anguli_oris_R" 4 5
  "Expressions.KissProtrudedClosedAndSmooth" 4 3
  "Expressions.DisgustAsymmetric" 4 3
  "FaceEnergy.SymplecticEulerKeepsTheEnergyBoundedWithoutDrift" 3 10
  "Expressions.SadnessCornersDown" 3 3
  "ViewCli.ScriptedJoySessionShowsThePanelAndMovesTheMouthCorners" 2 4
  "SimulateCli.Errors" 2 8
  "PhotoCommands.UserErrorsNameTheFileOrOption" 2 5
  "Jaw.StaticAndExplicitIntegratorsPlaceTheJaw" 2 15
  "Jaw.OpenPartsTheLipsAndClosesThemAgainLevel1" 2 0
  "FitResponseModel.TwoWorkersGiveTheSameModelAsOne" 2 7
  "FaceSkull.ImplicitSolversConvergeWithTheTissueOnTheBone" 2 18
  "FaceDeterminism.BackwardEulerIsBitIdenticalAcrossRunsAndThreadCounts" 2 7
  "SimulateCli.WritesFramesCsvSummaryAndProfile" 1 4
  "SimulateCli.StaticWithActivationParalysisAndWeakness" 1 5
  "RenderCli.ExpressionApexWithHeatMap" 1 5
  "PlotCli.ErrorsNameTheFileLineAndField" 1 4
  "Photo.ClearErrorsForBadImages" 1 5
  "MouthShape.SimulatedZygomaticusRaisesTheLeftCorner" 1 4
  "MouthShape.DlibOnTheRenderedFaceAgreesWithTheMapping" 1 5
  "JawCli.SimulateOpenReportsTheJaw" 1 5
  "Jaw.BitIdenticalWithOneAndTwoThreadsWhileTheJawMoves" 1 4
  "FaceStability.BackwardEulerStrongLoadLevel1" 1 3
  "FaceSolvePrecision.SingleAndDoubleDirectionsReachTheSameConvergedMotion" 1 8
)

if("$ENV{SABIOM_SANITIZER_BUILD}" STREQUAL "" OR "$ENV{SABIOM_SANITIZER_BUILD}" STREQUAL "0")
  set(_sabiom_column 1)
else()
  set(_sabiom_column 2)
endif()
set(_sabiom_slow)
list(LENGTH _sabiom_costs _sabiom_n)
math(EXPR _sabiom_last "${_sabiom_n} - 1")
foreach(_i RANGE 0 ${_sabiom_last} 3)
  math(EXPR _r "${_i} + 1")
  math(EXPR _a "${_i} + 2")
  list(GET _sabiom_costs ${_i} _name)
  list(GET _sabiom_costs ${_r} _release_s)
  list(GET _sabiom_costs ${_a} _sanitizer_s)
  math(EXPR _c "${_i} + ${_sabiom_column}")
  list(GET _sabiom_costs ${_c} _cost)
  if(_release_s GREATER_EQUAL 5 OR _sanitizer_s GREATER_EQUAL 5)
    list(APPEND _sabiom_slow "${_name}")
  endif()
  set_tests_properties("${_name}" PROPERTIES COST ${_cost})
endforeach()
# sabiom_tests_<module>_list: the tests discovered in each module's test program
# (gtest_discover_tests' TEST_LIST), labelled with the module.
foreach(_module tissue physics rig io render analysis apps)
  foreach(_name IN LISTS sabiom_tests_${_module}_list)
    list(FIND _sabiom_slow "${_name}" _k)
    if(_k GREATER -1)
      set_tests_properties("${_name}" PROPERTIES LABELS "slow;${_module}")
    else()
      set_tests_properties("${_name}" PROPERTIES LABELS "fast;${_module}")
    endif()
  endforeach()
endforeach()
