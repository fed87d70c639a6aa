"""The base of the panels of the "MotionNet" tab of the 3D viewport's sidebar."""

from __future__ import annotations


class SidebarPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "MotionNet"
